// The organized normal estimator on analytic surfaces seen by a pinhole camera: a roof
// (two planes meeting in a crease), a sphere, and missing readings.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "perception/organized_normals.h"

namespace glide::internal {
namespace {

constexpr int kWidth = 160;
constexpr int kHeight = 120;
constexpr double kFocal = 365.0;  // [px] about the Kinect V2's depth camera
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

Eigen::Vector3d Ray(int u, int v) { return {(u - kWidth / 2 + 0.5) / kFocal, (v - kHeight / 2 + 0.5) / kFocal, 1.0}; }

double AngleDeg(const pcl::Normal& n, const Eigen::Vector3d& truth) {
  const Eigen::Vector3d e(n.normal_x, n.normal_y, n.normal_z);
  return std::acos(std::clamp(e.normalized().dot(truth.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

// Every pixel's reading on a surface given as the depth along ray d = (x, y, 1) (the point
// is d times it), with Gaussian range noise of `sigma` metres along the ray.
template <typename Depth>
pcl::PointCloud<pcl::PointXYZ> AlongRays(Depth&& depth, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  pcl::PointCloud<pcl::PointXYZ> cloud(kWidth, kHeight);
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      const Eigen::Vector3d d = Ray(u, v);
      const Eigen::Vector3d p = d * depth(d) + (sigma > 0.0 ? noise(rng) : 0.0) * d.normalized();
      cloud[static_cast<std::size_t>(v) * kWidth + u].getVector3fMap() = p.cast<float>();
    }
  }
  return cloud;
}

// A roof toward the camera: z = 1 + |x| (45 degree faces, the crease along y at x = 0).
// Range noise of `sigma` metres along the ray.
pcl::PointCloud<pcl::PointXYZ> Roof(double sigma, unsigned seed) {
  return AlongRays([](const Eigen::Vector3d& d) { return 1.0 / (1.0 - std::abs(d.x())); }, sigma, seed);
}

Eigen::Vector3d RoofNormal(int u, int v) {
  return Ray(u, v).x() > 0.0 ? Eigen::Vector3d(1.0, 0.0, -1.0) : Eigen::Vector3d(-1.0, 0.0, -1.0);
}

TEST(OrganizedNormals, OneSidedWindowsKeepTheFacesOfACreaseApart) {
  const auto cloud = Roof(0.0, 1);
  pcl::PointCloud<pcl::Normal> normals;
  EstimateOrganizedNormals(cloud, OrganizedNormalOptions{5}, normals);
  ASSERT_EQ(normals.size(), cloud.size());
  int checked = 0;
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      // The pixels next to the crease (within one pixel) belong to both faces.
      if (std::abs(u - kWidth / 2 + 0.5) < 1.5) continue;
      const pcl::Normal& n = normals[static_cast<std::size_t>(v) * kWidth + u];
      ASSERT_TRUE(std::isfinite(n.normal_x)) << u << ", " << v;
      EXPECT_LT(AngleDeg(n, RoofNormal(u, v)), 0.5) << "pixel " << u << ", " << v;
      EXPECT_LT(n.curvature, 1e-4);  // the chosen window lies on one face
      ++checked;
    }
  }
  EXPECT_GT(checked, kWidth * kHeight * 9 / 10);
}

TEST(OrganizedNormals, NoisyCreaseStaysWithinAFewDegrees) {
  const auto cloud = Roof(0.0015, 2);  // 1.5 mm at 1 m, the Kinect V2's order
  pcl::PointCloud<pcl::Normal> normals;
  EstimateOrganizedNormals(cloud, OrganizedNormalOptions{5}, normals);
  int total = 0;
  int good = 0;
  int near_total = 0;
  int near_good = 0;
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      const double from_crease = std::abs(u - kWidth / 2 + 0.5);
      if (from_crease < 1.5) continue;
      const bool ok = AngleDeg(normals[static_cast<std::size_t>(v) * kWidth + u], RoofNormal(u, v)) < 5.0;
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
  pcl::PointCloud<pcl::Normal> normals;
  std::vector<std::uint8_t> at_crease;
  EstimateOrganizedNormals(cloud, OrganizedNormalOptions{5}, normals, &at_crease);
  ASSERT_EQ(at_crease.size(), cloud.size());
  std::vector<int> per_column(kWidth, 0);
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * kWidth + u;
      EXPECT_EQ(std::isfinite(normals[i].normal_x), !at_crease[i]) << u << ", " << v;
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
pcl::PointCloud<pcl::PointXYZ> Sphere(const Eigen::Vector3d& centre, double radius, int columns) {
  pcl::PointCloud<pcl::PointXYZ> cloud(kWidth, kHeight, pcl::PointXYZ(kNaN, kNaN, kNaN));
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < columns; ++u) {
      const Eigen::Vector3d d = Ray(u, v).normalized();
      const double b = d.dot(centre);
      const double disc = b * b - (centre.squaredNorm() - radius * radius);
      if (disc < 0.0) continue;
      cloud[static_cast<std::size_t>(v) * kWidth + u].getVector3fMap() = (d * (b - std::sqrt(disc))).cast<float>();
    }
  }
  return cloud;
}

TEST(OrganizedNormals, SphereNormalsPointAtTheCamera) {
  // A sphere of radius 0.3 m centred 1.3 m ahead: its front cap fills the image centre.
  const Eigen::Vector3d centre(0.0, 0.0, 1.3);
  constexpr double kRadius = 0.3;
  const auto cloud = Sphere(centre, kRadius, kWidth);
  pcl::PointCloud<pcl::Normal> normals;
  EstimateOrganizedNormals(cloud, OrganizedNormalOptions{5}, normals);
  // Away from the silhouette and the image border (every window on the sphere and in the
  // image), where the view is near-frontal (normal within 30 degrees of the view ray) the
  // plane of the centred window gives the normal; farther out the foreshortening moves the
  // window's centroid off the pixel and the error grows with the curvature (measured:
  // about 2 degrees at 40 and 4 at 57 degrees of incidence here).
  int frontal = 0;
  int oblique = 0;
  for (int v = 10; v < kHeight - 10; ++v) {
    for (int u = 10; u < kWidth - 10; ++u) {
      const auto& p = cloud[static_cast<std::size_t>(v) * kWidth + u];
      const auto& n = normals[static_cast<std::size_t>(v) * kWidth + u];
      if (!std::isfinite(p.x)) {
        EXPECT_FALSE(std::isfinite(n.normal_x)) << "a normal where there is no reading";
        continue;
      }
      bool inside = true;
      for (int dv = -10; dv <= 10 && inside; dv += 5) {
        for (int du = -10; du <= 10 && inside; du += 5) {
          inside = std::isfinite(cloud[static_cast<std::size_t>(v + dv) * kWidth + u + du].x);
        }
      }
      if (!inside) continue;
      const Eigen::Vector3d x = p.getVector3fMap().cast<double>();
      const Eigen::Vector3d outward = (x - centre).normalized();
      const Eigen::Vector3d e(n.normal_x, n.normal_y, n.normal_z);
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
pcl::PointCloud<pcl::PointXYZ> Corrugated(double sigma, unsigned seed) {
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

Eigen::Vector3d CorrugatedNormal(const pcl::PointXYZ& p) {
  constexpr double kAmplitude = 0.012, kWavelength = 0.12;
  const double slope = kAmplitude * 2.0 * M_PI / kWavelength * std::cos(2.0 * M_PI * p.x / kWavelength);
  return Eigen::Vector3d(slope, 0.0, -1.0).normalized();  // toward the camera
}

TEST(OrganizedNormals, CurvedSheetIsNotTakenForAFold) {
  for (const double sigma : {0.0, 0.0015}) {
    const auto cloud = Corrugated(sigma, 3);
    pcl::PointCloud<pcl::Normal> normals;
    EstimateOrganizedNormals(cloud, OrganizedNormalOptions{5}, normals);
    std::vector<double> errors;
    for (int v = 5; v < kHeight - 5; ++v) {
      for (int u = 5; u < kWidth - 5; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * kWidth + u;
        errors.push_back(AngleDeg(normals[i], CorrugatedNormal(cloud[i])));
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
  pcl::PointCloud<pcl::Normal> normals;
  EstimateOrganizedNormals(cloud, OrganizedNormalOptions{5}, normals);
  std::vector<double> errors;
  constexpr int kMargin = 2 * 5 + 5;  // the correction's reach plus a window
  for (int v = kMargin; v < kHeight - kMargin; ++v) {
    for (int u = kMargin; u < kWidth - kMargin; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * kWidth + u;
      errors.push_back(AngleDeg(normals[i], CorrugatedNormal(cloud[i])));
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
  pcl::PointCloud<pcl::Normal> normals;
  EstimateOrganizedNormals(cloud, OrganizedNormalOptions{5}, normals);
  int checked = 0;
  for (int v = kHeight / 2 - 10; v <= kHeight / 2 + 10; ++v) {
    for (int u = kCut - 3; u < kCut; ++u) {  // within 3 px of the cut: windows clipped by 3 to 5 px
      const std::size_t i = static_cast<std::size_t>(v) * kWidth + u;
      const Eigen::Vector3d outward = (cloud[i].getVector3fMap().cast<double>() - centre).normalized();
      EXPECT_LT(AngleDeg(normals[i], outward), 0.5) << "pixel " << u << ", " << v;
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
  auto turned = cloud;
  for (auto& p : turned) p.getVector3fMap() = turn * p.getVector3fMap();
  pcl::PointCloud<pcl::Normal> normals;
  pcl::PointCloud<pcl::Normal> turned_normals;
  std::vector<std::uint8_t> crease;
  std::vector<std::uint8_t> turned_crease;
  EstimateOrganizedNormals(cloud, OrganizedNormalOptions{5}, normals, &crease);
  EstimateOrganizedNormals(turned, OrganizedNormalOptions{5}, turned_normals, &turned_crease);
  EXPECT_EQ(crease, turned_crease);
  // A smooth sheet has (next to) no crease pixels.
  EXPECT_LE(std::count(crease.begin(), crease.end(), std::uint8_t{1}), static_cast<long>(cloud.size() / 1000));
  int same = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    ASSERT_EQ(turned_normals[i].getNormalVector3fMap().allFinite(), !crease[i]) << i;
    if (crease[i]) continue;
    const Eigen::Vector3f a = turn * normals[i].getNormalVector3fMap();
    // Float rounding of the turned readings, amplified by the third-order correction's
    // second differences, moves normals by up to about 0.02 degrees.
    same += AngleDeg(turned_normals[i], a.cast<double>()) < 0.05;
  }
  EXPECT_GE(same, static_cast<int>(cloud.size()) * 999 / 1000);
}

TEST(OrganizedNormals, IsolatedReadingsGetNoNormal) {
  pcl::PointCloud<pcl::PointXYZ> cloud(kWidth, kHeight, pcl::PointXYZ(kNaN, kNaN, kNaN));
  // Three lone pixels: no window holds a quarter of its pixels.
  cloud[10 * kWidth + 10].getVector3fMap() = Eigen::Vector3f(0.0f, 0.0f, 1.0f);
  cloud[10 * kWidth + 11].getVector3fMap() = Eigen::Vector3f(0.003f, 0.0f, 1.0f);
  cloud[11 * kWidth + 10].getVector3fMap() = Eigen::Vector3f(0.0f, 0.003f, 1.0f);
  pcl::PointCloud<pcl::Normal> normals;
  EstimateOrganizedNormals(cloud, OrganizedNormalOptions{5}, normals);
  for (const auto& n : normals) EXPECT_FALSE(std::isfinite(n.normal_x));
  // An empty cloud is fine too.
  pcl::PointCloud<pcl::PointXYZ> empty;
  EstimateOrganizedNormals(empty, OrganizedNormalOptions{5}, normals);
  EXPECT_TRUE(normals.empty());
}

}  // namespace
}  // namespace glide::internal
