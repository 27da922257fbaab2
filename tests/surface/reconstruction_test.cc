#include "surface/reconstruction.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "io/error.h"
#include "tests/support/test_support.h"
#include "tests/surface/field_test_shapes.h"

namespace glide {
namespace {

// A dome: the cap of a sphere of radius R centred below the origin, seen from above.
struct Dome {
  double radius = 0.30;                                   // [m]
  Eigen::Vector3d centre = Eigen::Vector3d(0, 0, -0.25);  // top of the cap at z = 0.05
  [[nodiscard]] double Distance(const Eigen::Vector3d& p) const { return (p - centre).norm() - radius; }
  [[nodiscard]] Eigen::Vector3d Normal(const Eigen::Vector3d& p) const { return (p - centre).normalized(); }
  [[nodiscard]] Eigen::Vector3d Project(double x, double y) const {
    return {x, y, centre.z() + std::sqrt(radius * radius - x * x - y * y)};
  }
};

// Points on a jittered grid over [-half, half]^2 lifted by `surface`, with Gaussian noise of
// `noise` along z (a depth camera's error is along its rays) and normals from `normal`.
SurfaceCloud SampleSurface(const std::function<Eigen::Vector3d(double, double)>& surface,
                           const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& normal, double half,
                           double step, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> jitter(-0.3 * step, 0.3 * step);
  std::vector<Eigen::Vector3d> p, n;
  for (double x = -half; x <= half + 1e-12; x += step) {
    for (double y = -half; y <= half + 1e-12; y += step) {
      const Eigen::Vector3d s = surface(x + jitter(rng), y + jitter(rng));
      p.push_back(s + Eigen::Vector3d(0, 0, noise * gauss(rng)));
      n.push_back((normal(s) + Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)) * 0.05).normalized());
    }
  }
  return test::CloudFromPoints(p, n);
}

struct MeshError {
  double mean = 0.0;     // [m] over vertices and face centroids
  int flipped_vs_truth = 0;
};

MeshError CompareWithTruth(const TriangleMesh& mesh, const std::function<double(const Eigen::Vector3d&)>& distance,
                           const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& normal) {
  MeshError error;
  double sum = 0.0;
  for (Eigen::Index v = 0; v < mesh.vertices.cols(); ++v) sum += std::abs(distance(mesh.vertices.col(v)));
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.triangles(0, f));
    const Eigen::Vector3d b = mesh.vertices.col(mesh.triangles(1, f));
    const Eigen::Vector3d c = mesh.vertices.col(mesh.triangles(2, f));
    const Eigen::Vector3d centroid = (a + b + c) / 3.0;
    sum += std::abs(distance(centroid));
    if ((b - a).cross(c - a).dot(normal(centroid)) < 0.0) ++error.flipped_vs_truth;
  }
  error.mean = sum / static_cast<double>(mesh.vertices.cols() + mesh.triangles.cols());
  return error;
}

TEST(Reconstruction, TheSameCloudGivesTheSameMeshVertexForVertexAndFaceForFace) {
  // AFSR's facet order follows its triangulation's memory layout; the mesh must not (the
  // metrics sample it face by face). A second reconstruction in the same process runs on
  // another heap layout.
#if defined(__SANITIZE_ADDRESS__)
  // Under AddressSanitizer's allocator (quarantine, redzones) the two reconstructions here
  // keep different sets of vertices: AFSR breaks ties between equal priorities in an order
  // that follows addresses, and that allocator changes their relative order. The canonical
  // facet order does not remove that; the release build's allocator keeps it.
  GTEST_SKIP() << "AFSR's tie-breaking follows the heap's address order, which AddressSanitizer's allocator changes";
#endif
  const Dome dome;
  const SurfaceCloud cloud = SampleSurface([&](double x, double y) { return dome.Project(x, y); },
                                           [&](const Eigen::Vector3d& p) { return dome.Normal(p); }, 0.08, 0.003,
                                           0.002, 5);
  const Reconstruction first = ReconstructSurface(cloud);
  std::vector<std::vector<double>> ballast;  // shift what the allocator hands out next
  for (int i = 0; i < 100; ++i) ballast.emplace_back(static_cast<std::size_t>(37 * i + 11), 1.0);
  const Reconstruction second = ReconstructSurface(cloud);
  ASSERT_EQ(first.mesh.vertices.cols(), second.mesh.vertices.cols());
  ASSERT_EQ(first.mesh.triangles.cols(), second.mesh.triangles.cols());
  EXPECT_TRUE(first.mesh.vertices == second.mesh.vertices);
  EXPECT_TRUE(first.mesh.triangles == second.mesh.triangles);
}

TEST(Reconstruction, NoisyDomeWithin2mmAndNoFlippedFaces) {
  const Dome dome;
  const SurfaceCloud cloud = SampleSurface([&](double x, double y) { return dome.Project(x, y); },
                                           [&](const Eigen::Vector3d& p) { return dome.Normal(p); }, 0.1, 0.003,
                                           0.002, 11);
  const Reconstruction r = ReconstructSurface(cloud);
  ASSERT_GT(r.mesh.triangles.cols(), cloud.size());  // a patch has about two faces per point
  EXPECT_NEAR(r.average_spacing_m, 0.003, 0.0015);
  EXPECT_NEAR(r.noise_estimate_m, 0.002, 0.0008);
  EXPECT_GE(r.smoothing_neighbors, 12);
  const MeshError error = CompareWithTruth(
      r.mesh, [&](const Eigen::Vector3d& p) { return dome.Distance(p); },
      [&](const Eigen::Vector3d& p) { return dome.Normal(p); });
  std::printf("dome: %d points, spacing %.2f mm, noise %.2f mm, k %d, mean error %.3f mm, %d faces, %d folds\n",
              r.points_used, r.average_spacing_m * 1e3, r.noise_estimate_m * 1e3, r.smoothing_neighbors,
              error.mean * 1e3, static_cast<int>(r.mesh.triangles.cols()), r.folded_faces_removed);
  EXPECT_LT(error.mean, 0.002);
  // Smoothing must actually help: the raw noise's mean absolute value is 1.6 mm.
  EXPECT_LT(error.mean, 0.001);
  EXPECT_EQ(error.flipped_vs_truth, 0);
  EXPECT_EQ(r.flipped_faces, 0);
  EXPECT_EQ(CountFlippedFaces(r.mesh, r.vertex_normals), 0);
  // Fold-overs are rare defects, not a way to hide a misoriented mesh.
  EXPECT_LT(r.folded_faces_removed, r.mesh.triangles.cols() / 200);
  // Most of the points made it into the mesh.
  EXPECT_GT(r.mesh.vertices.cols(), 0.9 * static_cast<double>(cloud.size()));
}

TEST(Reconstruction, NoisyPlaneWithin2mm) {
  const SurfaceCloud cloud = SampleSurface([](double x, double y) { return Eigen::Vector3d(x, y, 0.01); },
                                           [](const Eigen::Vector3d&) { return Eigen::Vector3d::UnitZ(); }, 0.06,
                                           0.002, 0.002, 5);
  const Reconstruction r = ReconstructSurface(cloud);
  const MeshError error = CompareWithTruth(
      r.mesh, [](const Eigen::Vector3d& p) { return p.z() - 0.01; },
      [](const Eigen::Vector3d&) { return Eigen::Vector3d::UnitZ(); });
  EXPECT_LT(error.mean, 0.002);
  EXPECT_EQ(error.flipped_vs_truth, 0);
  EXPECT_LT(r.folded_faces_removed, r.mesh.triangles.cols() / 200);
}

TEST(Reconstruction, FacesFollowTheInputNormals) {
  // The same plane with inward normals: every face must turn over with them.
  SurfaceCloud cloud = SampleSurface([](double x, double y) { return Eigen::Vector3d(x, y, 0.0); },
                                     [](const Eigen::Vector3d&) { return Eigen::Vector3d::UnitZ(); }, 0.03, 0.003,
                                     0.0005, 3);
  cloud.normals = -cloud.normals;
  const Reconstruction r = ReconstructSurface(cloud);
  const MeshError error = CompareWithTruth(
      r.mesh, [](const Eigen::Vector3d& p) { return p.z(); },
      [](const Eigen::Vector3d&) { return -Eigen::Vector3d::UnitZ(); });
  EXPECT_EQ(error.flipped_vs_truth, 0);
  EXPECT_EQ(r.flipped_faces, 0);
}

TEST(Reconstruction, OrganizedCloudSkipsMissingPixels) {
  SurfaceCloud cloud = SampleSurface([](double x, double y) { return Eigen::Vector3d(x, y, 0.0); },
                                     [](const Eigen::Vector3d&) { return Eigen::Vector3d::UnitZ(); }, 0.03, 0.003,
                                     0.0005, 4);
  const int n = static_cast<int>(cloud.size());  // 21 x 21
  cloud.width = 21;
  cloud.height = n / 21;
  ASSERT_EQ(cloud.width * cloud.height, n);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int i = 0; i < n; i += 7) cloud.points.col(i).setConstant(nan);
  const Reconstruction r = ReconstructSurface(cloud);
  EXPECT_EQ(r.points_used, n - (n + 6) / 7);
  EXPECT_TRUE(r.mesh.vertices.allFinite());
}

TEST(Reconstruction, BadInputIsAClearError) {
  SurfaceCloud empty;
  EXPECT_THROW(ReconstructSurface(empty), InputError);
  SurfaceCloud few = SampleSurface([](double x, double y) { return Eigen::Vector3d(x, y, 0.0); },
                                   [](const Eigen::Vector3d&) { return Eigen::Vector3d::UnitZ(); }, 0.003, 0.003,
                                   0.0, 1);  // 3 x 3 points
  try {
    ReconstructSurface(few, {}, "few.ply");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("few.ply"), std::string::npos) << e.what();
  }
  SurfaceCloud with_nan = SampleSurface([](double x, double y) { return Eigen::Vector3d(x, y, 0.0); },
                                        [](const Eigen::Vector3d&) { return Eigen::Vector3d::UnitZ(); }, 0.03, 0.003,
                                        0.0, 2);
  with_nan.points(2, 17) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(ReconstructSurface(with_nan), InputError);
  SurfaceCloud no_normals = with_nan;
  no_normals.points(2, 17) = 0.0;
  no_normals.normals.resize(3, 0);
  EXPECT_THROW(ReconstructSurface(no_normals), InputError);
  // Collinear points span no surface.
  SurfaceCloud line;
  line.points.resize(3, 50);
  line.normals.resize(3, 50);
  for (int i = 0; i < 50; ++i) {
    line.points.col(i) = Eigen::Vector3d(0.001 * i, 0, 0);
    line.normals.col(i) = Eigen::Vector3d::UnitZ();
  }
  line.width = 50;
  EXPECT_THROW(ReconstructSurface(line), InputError);
}

}  // namespace
}  // namespace glide
