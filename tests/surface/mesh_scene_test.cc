#include "surface/mesh_scene.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <thread>

#include <gtest/gtest.h>

#include "io/error.h"

namespace glide {
namespace {

constexpr double kPi = std::numbers::pi;

// UV sphere, outward winding. Chord error of the tessellation is about R (1 - cos(pi / n_lon)).
TriangleMesh UvSphere(const Eigen::Vector3d& center, double radius, int n_lat, int n_lon) {
  TriangleMesh mesh;
  std::vector<Eigen::Vector3d> vertices;
  vertices.push_back(center + Eigen::Vector3d(0, 0, radius));  // north pole
  for (int i = 1; i < n_lat; ++i) {
    const double theta = kPi * i / n_lat;
    for (int j = 0; j < n_lon; ++j) {
      const double phi = 2.0 * kPi * j / n_lon;
      vertices.push_back(center + radius * Eigen::Vector3d(std::sin(theta) * std::cos(phi),
                                                           std::sin(theta) * std::sin(phi), std::cos(theta)));
    }
  }
  vertices.push_back(center + Eigen::Vector3d(0, 0, -radius));  // south pole
  const int south = static_cast<int>(vertices.size()) - 1;
  auto ring = [&](int i, int j) { return 1 + (i - 1) * n_lon + (j % n_lon); };
  std::vector<Eigen::Vector3i> faces;
  for (int j = 0; j < n_lon; ++j) faces.emplace_back(0, ring(1, j), ring(1, j + 1));
  for (int i = 1; i < n_lat - 1; ++i) {
    for (int j = 0; j < n_lon; ++j) {
      faces.emplace_back(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1));
      faces.emplace_back(ring(i, j), ring(i + 1, j + 1), ring(i, j + 1));
    }
  }
  for (int j = 0; j < n_lon; ++j) faces.emplace_back(south, ring(n_lat - 1, j + 1), ring(n_lat - 1, j));
  mesh.vertices.resize(3, static_cast<Eigen::Index>(vertices.size()));
  for (std::size_t i = 0; i < vertices.size(); ++i) mesh.vertices.col(static_cast<Eigen::Index>(i)) = vertices[i];
  mesh.triangles.resize(3, static_cast<Eigen::Index>(faces.size()));
  for (std::size_t f = 0; f < faces.size(); ++f) mesh.triangles.col(static_cast<Eigen::Index>(f)) = faces[f];
  return mesh;
}

// Square grid in the plane z = 0 over [-half, half]^2, normals +z.
TriangleMesh PlaneGrid(double half, int n) {
  TriangleMesh mesh;
  mesh.vertices.resize(3, (n + 1) * (n + 1));
  for (int i = 0; i <= n; ++i) {
    for (int j = 0; j <= n; ++j) {
      mesh.vertices.col(i * (n + 1) + j) = Eigen::Vector3d(-half + 2.0 * half * j / n, -half + 2.0 * half * i / n, 0.0);
    }
  }
  mesh.triangles.resize(3, 2 * n * n);
  int f = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const int a = i * (n + 1) + j;
      const int b = a + 1;
      const int c = a + (n + 1);
      const int d = c + 1;
      mesh.triangles.col(f++) = Eigen::Vector3i(a, b, d);
      mesh.triangles.col(f++) = Eigen::Vector3i(a, d, c);
    }
  }
  return mesh;
}

// Axis-aligned cube [-1, 1]^3 with 12 triangles, outward winding: its closest features are
// mostly edges and vertices, where the sign needs the pseudo-normal.
TriangleMesh Cube() {
  TriangleMesh mesh;
  mesh.vertices.resize(3, 8);
  for (int i = 0; i < 8; ++i) {
    mesh.vertices.col(i) = Eigen::Vector3d((i & 1) ? 1.0 : -1.0, (i & 2) ? 1.0 : -1.0, (i & 4) ? 1.0 : -1.0);
  }
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  mesh.triangles.resize(3, 12);
  for (int q = 0; q < 6; ++q) {
    mesh.triangles.col(2 * q) = Eigen::Vector3i(quads[q][0], quads[q][1], quads[q][2]);
    mesh.triangles.col(2 * q + 1) = Eigen::Vector3i(quads[q][0], quads[q][2], quads[q][3]);
  }
  return mesh;
}

double CubeSignedDistance(const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = p.cwiseAbs() - Eigen::Vector3d::Ones();
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

Eigen::Matrix3Xd RandomPoints(int n, double lo, double hi, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(lo, hi);
  Eigen::Matrix3Xd points(3, n);
  for (int i = 0; i < n; ++i) points.col(i) = Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));
  return points;
}

TEST(ClosestPointOnTriangle, ReportsFaceEdgeAndVertexRegions) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  auto face = internal::ClosestPointOnTriangle({0.2, 0.3, 0.5}, a, b, c);
  EXPECT_EQ(face.feature, MeshFeature::kFace);
  EXPECT_TRUE(face.point.isApprox(Eigen::Vector3d(0.2, 0.3, 0.0)));
  auto edge = internal::ClosestPointOnTriangle({0.5, -1.0, 0.3}, a, b, c);
  EXPECT_EQ(edge.feature, MeshFeature::kEdge);
  EXPECT_EQ(edge.feature_index, 0);
  EXPECT_TRUE(edge.point.isApprox(Eigen::Vector3d(0.5, 0.0, 0.0)));
  auto hypotenuse = internal::ClosestPointOnTriangle({1.0, 1.0, 0.0}, a, b, c);
  EXPECT_EQ(hypotenuse.feature, MeshFeature::kEdge);
  EXPECT_EQ(hypotenuse.feature_index, 1);
  EXPECT_TRUE(hypotenuse.point.isApprox(Eigen::Vector3d(0.5, 0.5, 0.0)));
  auto corner = internal::ClosestPointOnTriangle({-1.0, 2.0, 1.0}, a, b, c);
  EXPECT_EQ(corner.feature, MeshFeature::kVertex);
  EXPECT_EQ(corner.feature_index, 2);
  EXPECT_TRUE(corner.point.isApprox(c));
}

TEST(MeshScene, SphereClosestPointAndSignedDistanceMatchAnalytic) {
  const Eigen::Vector3d center(0.3, -0.1, 0.2);
  const double radius = 0.1;
  const MeshScene scene(UvSphere(center, radius, 64, 128), "sphere");
  // Tessellation error bound: the mesh lies between the sphere and its inscribed polytope.
  const double tolerance = radius * (1.0 - std::cos(kPi / 64.0)) + 1e-9;
  const Eigen::Matrix3Xd offsets = RandomPoints(2000, -0.25, 0.25, 7);
  int inside = 0;
  for (Eigen::Index i = 0; i < offsets.cols(); ++i) {
    const Eigen::Vector3d p = center + offsets.col(i);
    const double r = offsets.col(i).norm();
    if (r < 0.01) continue;
    const double expected = r - radius;
    const ClosestPoint closest = scene.Closest(p);
    ASSERT_TRUE(closest.found);
    EXPECT_NEAR(closest.distance, std::abs(expected), tolerance) << "point " << p.transpose();
    EXPECT_NEAR((closest.point - center).norm(), radius, tolerance);
    const double signed_distance = scene.SignedDistance(p);
    EXPECT_NEAR(signed_distance, expected, tolerance) << "point " << p.transpose();
    if (std::abs(expected) > tolerance) {
      EXPECT_EQ(signed_distance > 0, expected > 0);
    }
    inside += expected < 0 ? 1 : 0;
  }
  EXPECT_GT(inside, 30);  // the sample really tests both sides (about 3% of the box is inside)
}

TEST(MeshScene, PlaneSignedDistanceIsHeightEverywhere) {
  const MeshScene scene(PlaneGrid(1.0, 20), "plane");
  const Eigen::Matrix3Xd points = RandomPoints(3000, -0.9, 0.9, 11);
  const Eigen::VectorXd batch = scene.SignedDistanceBatch(points);
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    EXPECT_NEAR(scene.SignedDistance(points.col(i)), points(2, i), 1e-12);
    EXPECT_NEAR(batch(i), points(2, i), 1e-12);
    const ClosestPoint closest = scene.Closest(points.col(i));
    EXPECT_NEAR((closest.point - Eigen::Vector3d(points(0, i), points(1, i), 0.0)).norm(), 0.0, 1e-12);
  }
  // Exactly on a grid vertex and on an edge: distance from the vertex/edge features.
  EXPECT_NEAR(scene.SignedDistance({0.1, 0.1, -0.02}), -0.02, 1e-12);
  EXPECT_NEAR(scene.SignedDistance({0.15, 0.1, 0.03}), 0.03, 1e-12);
}

TEST(MeshScene, CubeSignIsRightNearEdgesAndCorners) {
  const MeshScene scene(Cube(), "cube");
  const Eigen::Matrix3Xd points = RandomPoints(5000, -1.6, 1.6, 3);
  int edge_or_vertex = 0;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d p = points.col(i);
    const double expected = CubeSignedDistance(p);
    EXPECT_NEAR(scene.SignedDistance(p), expected, 1e-12) << "point " << p.transpose();
    const ClosestPoint closest = scene.Closest(p);
    edge_or_vertex += closest.feature != MeshFeature::kFace ? 1 : 0;
  }
  EXPECT_GT(edge_or_vertex, 1000);  // most outside points have an edge or a corner closest
}

TEST(MeshScene, MaxRadiusLimitsTheSearch) {
  const MeshScene scene(PlaneGrid(1.0, 4), "plane");
  EXPECT_FALSE(scene.Closest({0.0, 0.0, 0.5}, 0.1).found);
  EXPECT_TRUE(std::isnan(scene.SignedDistance({0.0, 0.0, 0.5}, 0.1)));
  const ClosestPoint near = scene.Closest({0.0, 0.0, 0.05}, 0.1);
  ASSERT_TRUE(near.found);
  EXPECT_NEAR(near.distance, 0.05, 1e-12);
}

TEST(MeshScene, RaysHitTheSphereWhereAnalyticSaysAndMissBeside) {
  const Eigen::Vector3d center(0.0, 0.0, 0.0);
  const double radius = 0.2;
  const MeshScene scene(UvSphere(center, radius, 64, 128), "sphere");
  const double tolerance = radius * (1.0 - std::cos(kPi / 64.0)) + 1e-5;  // plus float
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> offset(-0.19, 0.19);
  for (int i = 0; i < 500; ++i) {
    const double y = offset(rng);
    const double z = offset(rng);
    if (y * y + z * z > 0.17 * 0.17) continue;  // stay off the silhouette
    const Eigen::Vector3d origin(-1.0, y, z);
    const Eigen::Vector3d direction(1.0, 0.0, 0.0);
    const auto hit = scene.Intersect(origin, direction);
    ASSERT_TRUE(hit.has_value());
    const double expected_t = 1.0 - std::sqrt(radius * radius - y * y - z * z);
    EXPECT_NEAR(hit->t, expected_t, 2.0 * tolerance);
    EXPECT_GT(hit->normal.dot(hit->point.normalized()), 0.99);  // outward, radial
    EXPECT_TRUE(scene.Occluded(origin, direction));
    EXPECT_FALSE(scene.Occluded(origin, direction, 0.0, expected_t - 0.01));
  }
  EXPECT_FALSE(scene.Intersect({-1.0, 0.25, 0.0}, {1.0, 0.0, 0.0}).has_value());
  EXPECT_FALSE(scene.Occluded({-1.0, 0.25, 0.0}, {1.0, 0.0, 0.0}));
  // Ray pointing away, and a range ending before the sphere.
  EXPECT_FALSE(scene.Intersect({-1.0, 0.0, 0.0}, {-1.0, 0.0, 0.0}).has_value());
  EXPECT_FALSE(scene.Intersect({-1.0, 0.0, 0.0}, {1.0, 0.0, 0.0}, 0.0, 0.5).has_value());
}

TEST(MeshScene, IntersectBatchAgreesWithSingleRays) {
  const MeshScene scene(UvSphere({0, 0, 0}, 0.2, 32, 64), "sphere");
  const int n = 1237;  // not a multiple of 16
  Eigen::Matrix3Xd origins = RandomPoints(n, -0.1, 0.1, 21);
  origins.row(2).setConstant(1.0);
  Eigen::Matrix3Xd directions = RandomPoints(n, -0.3, 0.3, 22);
  directions.row(2).setConstant(-1.0);
  directions.colwise().normalize();
  std::vector<std::optional<RayHit>> batch;
  scene.IntersectBatch(origins, directions, batch);
  ASSERT_EQ(batch.size(), static_cast<std::size_t>(n));
  int hits = 0;
  for (int i = 0; i < n; ++i) {
    const auto single = scene.Intersect(origins.col(i), directions.col(i));
    ASSERT_EQ(single.has_value(), batch[i].has_value()) << "ray " << i;
    if (!single) continue;
    ++hits;
    EXPECT_EQ(single->triangle, batch[i]->triangle);
    EXPECT_NEAR(single->t, batch[i]->t, 1e-6);
  }
  EXPECT_GT(hits, n / 3);
  EXPECT_LT(hits, n);
  EXPECT_THROW(scene.IntersectBatch(origins, directions.leftCols(3), batch), InputError);
}

TEST(MeshScene, ThreadsSharingOneSceneAgree) {
  const MeshScene scene(UvSphere({0, 0, 0}, 0.1, 48, 96), "sphere");
  const Eigen::Matrix3Xd points = RandomPoints(4000, -0.3, 0.3, 31);
  std::vector<ClosestPoint> batch;
  scene.ClosestBatch(points, batch);
  std::vector<double> from_threads(static_cast<std::size_t>(points.cols()));
  auto work = [&](Eigen::Index begin, Eigen::Index end) {
    for (Eigen::Index i = begin; i < end; ++i) from_threads[i] = scene.SignedDistance(points.col(i));
  };
  std::thread first(work, 0, 2000);
  std::thread second(work, 2000, 4000);
  first.join();
  second.join();
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const ClosestPoint single = scene.Closest(points.col(i));
    EXPECT_EQ(single.triangle, batch[i].triangle);
    EXPECT_DOUBLE_EQ(single.distance, batch[i].distance);
    EXPECT_DOUBLE_EQ(std::abs(from_threads[i]), single.distance);
  }
}

TEST(MeshScene, RejectsBadMeshesWithTheirName) {
  TriangleMesh empty;
  EXPECT_THROW(MeshScene(empty, "empty.ply"), InputError);
  TriangleMesh nan_mesh = Cube();
  nan_mesh.vertices(1, 3) = std::numeric_limits<double>::quiet_NaN();
  try {
    MeshScene scene(nan_mesh, "nan.ply");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("nan.ply"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("vertex 3"), std::string::npos) << e.what();
  }
  TriangleMesh bad_index = Cube();
  bad_index.triangles(2, 5) = 8;
  EXPECT_THROW(MeshScene(bad_index, "index.ply"), InputError);
  bad_index.triangles(2, 5) = -1;
  EXPECT_THROW(MeshScene(bad_index, "index.ply"), InputError);
}

}  // namespace
}  // namespace glide
