// The organized normal estimator on analytic surfaces seen by a pinhole camera: a roof
// (two planes meeting in a crease), a sphere, and missing readings.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "perception/organized_normals.h"

namespace glide::internal {
namespace {

constexpr int kWidth = 160;
constexpr int kHeight = 120;
constexpr double kFocal = 365.0;  // [px] about the Kinect V2's depth camera
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

Eigen::Vector3d Ray(int u, int v) { return {(u - kWidth / 2 + 0.5) / kFocal, (v - kHeight / 2 + 0.5) / kFocal, 1.0}; }

// A cloud of kWidth x kHeight pixels (3 x N, row-major), NaN where there is no reading.
using Cloud = Eigen::Matrix3Xf;

OrganizedNormals Estimate(const Cloud& cloud) {
  return EstimateOrganizedNormals(cloud, kWidth, kHeight, OrganizedNormalOptions{5});
}

double AngleDeg(const Eigen::Vector3f& n, const Eigen::Vector3d& truth) {
  const Eigen::Vector3d e = n.cast<double>();
  return std::acos(std::clamp(e.normalized().dot(truth.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

// Every pixel's reading on a surface given as the depth along ray d = (x, y, 1) (the point
// is d times it), with Gaussian range noise of `sigma` metres along the ray.
template <typename Depth>
Cloud AlongRays(Depth&& depth, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  Cloud cloud(3, kWidth * kHeight);
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      const Eigen::Vector3d d = Ray(u, v);
      const Eigen::Vector3d p = d * depth(d) + (sigma > 0.0 ? noise(rng) : 0.0) * d.normalized();
      cloud.col(v * kWidth + u) = p.cast<float>();
    }
  }
  return cloud;
}

// A roof toward the camera: z = 1 + |x| (45 degree faces, the crease along y at x = 0).
// Range noise of `sigma` metres along the ray.
Cloud Roof(double sigma, unsigned seed) {
  return AlongRays([](const Eigen::Vector3d& d) { return 1.0 / (1.0 - std::abs(d.x())); }, sigma, seed);
}

Eigen::Vector3d RoofNormal(int u, int v) {
  return Ray(u, v).x() > 0.0 ? Eigen::Vector3d(1.0, 0.0, -1.0) : Eigen::Vector3d(-1.0, 0.0, -1.0);
}

TEST(OrganizedNormals, OneSidedWindowsKeepTheFacesOfACreaseApart) {
  const auto cloud = Roof(0.0, 1);
  const OrganizedNormals normals = Estimate(cloud);
  ASSERT_EQ(normals.normals.cols(), cloud.cols());
  int checked = 0;
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      // The pixels next to the crease (within one pixel) belong to both faces.
      if (std::abs(u - kWidth / 2 + 0.5) < 1.5) continue;
      const Eigen::Vector3f n = normals.normals.col(v * kWidth + u);
      ASSERT_TRUE(std::isfinite(n.x())) << u << ", " << v;
      EXPECT_LT(AngleDeg(n, RoofNormal(u, v)), 0.5) << "pixel " << u << ", " << v;
      EXPECT_LT(normals.variation[v * kWidth + u], 1e-4);  // the chosen window lies on one face
      ++checked;
    }
  }
  EXPECT_GT(checked, kWidth * kHeight * 9 / 10);
}

TEST(OrganizedNormals, NoisyCreaseStaysWithinAFewDegrees) {
  const auto cloud = Roof(0.0015, 2);  // 1.5 mm at 1 m, the Kinect V2's order
  const OrganizedNormals normals = Estimate(cloud);
  int total = 0;
  int good = 0;
  int near_total = 0;
  int near_good = 0;
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      const double from_crease = std::abs(u - kWidth / 2 + 0.5);
      if (from_crease < 1.5) continue;
      const bool ok = AngleDeg(normals.normals.col(v * kWidth + u), RoofNormal(u, v)) < 5.0;
      ++total;
      good += ok;
      if (from_crease < 6.0) {  // within the centred window's reach of the crease
        ++near_total;
        near_good += ok;
      }
    }
  }
  EXPECT_GE(good, total * 97 / 100);
  EXPECT_GE(near_good, near_total * 85 / 100) << near_good << " of " << near_total << " pixels near the crease";
}

// On the crease itself the surface has no normal: the pixels there (as close to the other
// face's plane as its own readings lie) are marked and get none; all others keep theirs.
TEST(OrganizedNormals, PixelsOnTheCreaseGetNoNormal) {
  const auto cloud = Roof(0.0015, 5);
  const OrganizedNormals normals = Estimate(cloud);
  const std::vector<std::uint8_t>& at_crease = normals.at_crease;
  ASSERT_EQ(static_cast<Eigen::Index>(at_crease.size()), cloud.cols());
  std::vector<int> per_column(kWidth, 0);
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * kWidth + u;
      EXPECT_EQ(std::isfinite(normals.normals(0, static_cast<Eigen::Index>(i))), !at_crease[i]) << u << ", " << v;
      per_column[static_cast<std::size_t>(u)] += at_crease[i];
    }
  }
  for (int u = 0; u < kWidth; ++u) {
    const double from_crease = std::abs(u - kWidth / 2 + 0.5);  // [px]
    const int marked = per_column[static_cast<std::size_t>(u)];
    if (from_crease > 2.0) {
      EXPECT_EQ(marked, 0) << "column " << u;
    } else if (from_crease < 1.0) {
      EXPECT_GE(marked, kHeight / 2) << "column " << u;  // 1.5 mm of noise: most, not all
    }
  }
}

// The near side of a sphere, seen in the columns left of `columns` (NaN elsewhere).
Cloud Sphere(const Eigen::Vector3d& centre, double radius, int columns) {
  Cloud cloud = Cloud::Constant(3, kWidth * kHeight, kNaN);
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < columns; ++u) {
      const Eigen::Vector3d d = Ray(u, v).normalized();
      const double b = d.dot(centre);
      const double disc = b * b - (centre.squaredNorm() - radius * radius);
      if (disc < 0.0) continue;
      cloud.col(v * kWidth + u) = (d * (b - std::sqrt(disc))).cast<float>();
    }
  }
  return cloud;
}

TEST(OrganizedNormals, SphereNormalsPointAtTheCamera) {
  // A sphere of radius 0.3 m centred 1.3 m ahead: its front cap fills the image centre.
  const Eigen::Vector3d centre(0.0, 0.0, 1.3);
  constexpr double kRadius = 0.3;
  const auto cloud = Sphere(centre, kRadius, kWidth);
  const OrganizedNormals normals = Estimate(cloud);
  // Away from the silhouette and the image border (every window on the sphere and in the
  // image), where the view is near-frontal (normal within 30 degrees of the view ray) the
  // plane of the centred window gives the normal; farther out the foreshortening moves the
  // window's centroid off the pixel and the error grows with the curvature (measured:
  // about 2 degrees at 40 and 4 at 57 degrees of incidence here).
  int frontal = 0;
  int oblique = 0;
  for (int v = 10; v < kHeight - 10; ++v) {
    for (int u = 10; u < kWidth - 10; ++u) {
      const Eigen::Vector3f p = cloud.col(v * kWidth + u);
      const Eigen::Vector3f n = normals.normals.col(v * kWidth + u);
      if (!std::isfinite(p.x())) {
        EXPECT_FALSE(std::isfinite(n.x())) << "a normal where there is no reading";
        continue;
      }
      bool inside = true;
      for (int dv = -10; dv <= 10 && inside; dv += 5) {
        for (int du = -10; du <= 10 && inside; du += 5) {
          inside = std::isfinite(cloud(0, (v + dv) * kWidth + u + du));
        }
      }
      if (!inside) continue;
      const Eigen::Vector3d x = p.cast<double>();
      const Eigen::Vector3d outward = (x - centre).normalized();
      const Eigen::Vector3d e = n.cast<double>();
      EXPECT_GT(e.dot(-x), 0.0) << "not toward the camera";
      const double incidence = std::acos(outward.dot(-x.normalized())) * 180.0 / M_PI;
      if (incidence < 30.0) {
        EXPECT_LT(AngleDeg(n, outward), 0.5) << "pixel " << u << ", " << v << ", incidence " << incidence;
        ++frontal;
      } else if (incidence < 50.0) {
        EXPECT_LT(AngleDeg(n, outward), 4.0) << "pixel " << u << ", " << v << ", incidence " << incidence;
        ++oblique;
      }
    }
  }
  EXPECT_GT(frontal, 500);
  EXPECT_GT(oblique, 100);
}

// A corrugated sheet z = 1 + A sin(2 pi x / L) facing the camera (A = 12 mm, L = 12 cm, so
// the radius of curvature comes down to 3 cm, about the window's width at 1 m). Where it
// curves most, one-sided windows fit planes better than the centred one, as at a fold; a
// quadric takes that curvature up, so no pixel is taken for a fold.
Cloud Corrugated(double sigma, unsigned seed) {
  constexpr double kAmplitude = 0.012, kWavelength = 0.12;
  return AlongRays(
      [](const Eigen::Vector3d& d) {
        // The ray's depth t on the sheet: t = 1 + A sin(k t d.x), by fixed-point iteration.
        double t = 1.0;
        for (int it = 0; it < 50; ++it) t = 1.0 + kAmplitude * std::sin(2.0 * M_PI * t * d.x() / kWavelength);
        return t;
      },
      sigma, seed);
}

Eigen::Vector3d CorrugatedNormal(const Eigen::Vector3f& p) {
  constexpr double kAmplitude = 0.012, kWavelength = 0.12;
  const double slope = kAmplitude * 2.0 * M_PI / kWavelength * std::cos(2.0 * M_PI * p.x() / kWavelength);
  return Eigen::Vector3d(slope, 0.0, -1.0).normalized();  // toward the camera
}

TEST(OrganizedNormals, CurvedSheetIsNotTakenForAFold) {
  for (const double sigma : {0.0, 0.0015}) {
    const auto cloud = Corrugated(sigma, 3);
    const OrganizedNormals normals = Estimate(cloud);
    std::vector<double> errors;
    for (int v = 5; v < kHeight - 5; ++v) {
      for (int u = 5; u < kWidth - 5; ++u) {
        const Eigen::Index i = v * kWidth + u;
        errors.push_back(AngleDeg(normals.normals.col(i), CorrugatedNormal(cloud.col(i))));
      }
    }
    std::sort(errors.begin(), errors.end());
    const double p95 = errors[errors.size() * 95 / 100];
    const double worst = errors.back();
    // Noise-free, what is left is the window's smoothing of the slope (a few percent of it
    // where the slope is steepest, up to 32 degrees); with 1.5 mm of noise, about 1 degree more.
    EXPECT_LT(p95, sigma > 0.0 ? 4.0 : 2.5) << "sigma " << sigma;
    EXPECT_LT(worst, sigma > 0.0 ? 8.0 : 3.0) << "sigma " << sigma;
  }
}

// Noise-free, a window's least-squares slope still takes up the sheet's third derivative (on
// this sheet up to 2 degrees where the slope is steepest, 32 degrees); the third-order
// correction takes it out wherever the slope field reaches two half windows each way.
TEST(OrganizedNormals, ThirdOrderCorrectionRemovesTheWindowsSmoothingOfTheSlope) {
  const auto cloud = Corrugated(0.0, 3);
  const OrganizedNormals normals = Estimate(cloud);
  std::vector<double> errors;
  constexpr int kMargin = 2 * 5 + 5;  // the correction's reach plus a window
  for (int v = kMargin; v < kHeight - kMargin; ++v) {
    for (int u = kMargin; u < kWidth - kMargin; ++u) {
      const Eigen::Index i = v * kWidth + u;
      errors.push_back(AngleDeg(normals.normals.col(i), CorrugatedNormal(cloud.col(i))));
    }
  }
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() * 95 / 100], 0.4);  // 1.7 without the correction
  EXPECT_LT(errors.back(), 0.8);                     // 1.9 without
}

// A sphere's cap cut off along a vertical line: next to the cut every window is clipped to
// one side, and a plane's normal is that of its centroid, pixels away on a curved surface.
// The quadric's tangent plane at the pixel is not.
TEST(OrganizedNormals, ClippedWindowsOnACurvedSurfaceGiveThePixelsNormal) {
  const Eigen::Vector3d centre(0.0, 0.0, 1.1);
  constexpr double kRadius = 0.12;
  constexpr int kCut = kWidth / 2 + 10;
  const auto cloud = Sphere(centre, kRadius, kCut);
  const OrganizedNormals normals = Estimate(cloud);
  int checked = 0;
  for (int v = kHeight / 2 - 10; v <= kHeight / 2 + 10; ++v) {
    for (int u = kCut - 3; u < kCut; ++u) {  // within 3 px of the cut: windows clipped by 3 to 5 px
      const Eigen::Index i = v * kWidth + u;
      const Eigen::Vector3d outward = (cloud.col(i).cast<double>() - centre).normalized();
      EXPECT_LT(AngleDeg(normals.normals.col(i), outward), 0.5) << "pixel " << u << ", " << v;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 63);
}

// The fits take the rays about the cloud's mean viewing direction, so a cloud in any frame
// with the sensor at the origin (here turned 120 degrees, most points behind the z = 0 plane)
// gets the same normals, turned.
TEST(OrganizedNormals, NormalsDoNotDependOnTheSensorFramesOrientation) {
  const auto cloud = Corrugated(0.0015, 4);
  const Eigen::Matrix3f turn = Eigen::AngleAxisf(2.0f * static_cast<float>(M_PI) / 3.0f, Eigen::Vector3f(1, 1, 0).normalized()).toRotationMatrix();
  Cloud turned = cloud;
  for (Eigen::Index i = 0; i < turned.cols(); ++i) turned.col(i) = turn * cloud.col(i);
  const OrganizedNormals normals = Estimate(cloud);
  const OrganizedNormals turned_normals = Estimate(turned);
  const std::vector<std::uint8_t>& crease = normals.at_crease;
  EXPECT_EQ(crease, turned_normals.at_crease);
  // A smooth sheet has (next to) no crease pixels.
  EXPECT_LE(std::count(crease.begin(), crease.end(), std::uint8_t{1}), static_cast<long>(cloud.cols() / 1000));
  int same = 0;
  for (Eigen::Index i = 0; i < cloud.cols(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    ASSERT_EQ(turned_normals.normals.col(i).allFinite(), !crease[k]) << i;
    if (crease[k]) continue;
    const Eigen::Vector3f a = turn * normals.normals.col(i);
    // Float rounding of the turned readings, amplified by the third-order correction's
    // second differences, moves normals by up to about 0.02 degrees.
    same += AngleDeg(turned_normals.normals.col(i), a.cast<double>()) < 0.05;
  }
  EXPECT_GE(same, static_cast<int>(cloud.cols()) * 999 / 1000);
}

TEST(OrganizedNormals, IsolatedReadingsGetNoNormal) {
  Cloud cloud = Cloud::Constant(3, kWidth * kHeight, kNaN);
  // Three lone pixels: no window holds a quarter of its pixels.
  cloud.col(10 * kWidth + 10) = Eigen::Vector3f(0.0f, 0.0f, 1.0f);
  cloud.col(10 * kWidth + 11) = Eigen::Vector3f(0.003f, 0.0f, 1.0f);
  cloud.col(11 * kWidth + 10) = Eigen::Vector3f(0.0f, 0.003f, 1.0f);
  const OrganizedNormals normals = Estimate(cloud);
  for (Eigen::Index i = 0; i < normals.normals.cols(); ++i) EXPECT_FALSE(std::isfinite(normals.normals(0, i)));
  // An empty cloud is fine too.
  const OrganizedNormals empty = EstimateOrganizedNormals(Cloud(3, 0), 0, 0, OrganizedNormalOptions{5});
  EXPECT_EQ(empty.normals.cols(), 0);
}

TEST(OrganizedNormals, BadSizesAndOptionsThrow) {
  EXPECT_THROW(EstimateOrganizedNormals(Cloud(3, 10), 4, 2, OrganizedNormalOptions{}), std::invalid_argument);
  OrganizedNormalOptions o;
  o.fold_residual_ratio = 0.5;  // a centred window would always be a fold
  EXPECT_THROW(o.Validate(), std::invalid_argument);
  EXPECT_NO_THROW(OrganizedNormalOptions{}.Validate());
}

}  // namespace
}  // namespace glide::internal
