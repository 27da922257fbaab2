// The built-in workpieces of `glide synth` and the placement of a mesh file on the table.

#include <algorithm>
#include <cmath>
#include <functional>
#include <iterator>
#include <numbers>

#include <Eigen/Geometry>

#include <fmt/format.h>

#include "apps/synth/synth.h"
#include "io/error.h"
#include "io/formats.h"

namespace glide::synth {
namespace {

constexpr double kPi = std::numbers::pi;

struct MeshBuilder {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;

  int Add(const Eigen::Vector3d& v) {
    vertices.push_back(v);
    return static_cast<int>(vertices.size()) - 1;
  }
  void Triangle(int a, int b, int c) { triangles.emplace_back(a, b, c); }

  /// Vertical wall from a closed loop (counter-clockwise seen from above) down to z = floor:
  /// outward normals (to the right of the direction of travel).
  void Skirt(const std::vector<int>& loop, double floor) {
    std::vector<int> bottom;
    bottom.reserve(loop.size());
    for (int top : loop) {
      const Eigen::Vector3d v = vertices[static_cast<std::size_t>(top)];
      bottom.push_back(Add({v.x(), v.y(), floor}));
    }
    const std::size_t n = loop.size();
    for (std::size_t j = 0; j < n; ++j) {
      const std::size_t k = (j + 1) % n;
      Triangle(loop[j], bottom[j], bottom[k]);
      Triangle(loop[j], bottom[k], loop[k]);
    }
  }

  [[nodiscard]] TriangleMesh Build() const {
    TriangleMesh mesh;
    mesh.vertices.resize(3, static_cast<Eigen::Index>(vertices.size()));
    for (std::size_t i = 0; i < vertices.size(); ++i) mesh.vertices.col(static_cast<Eigen::Index>(i)) = vertices[i];
    mesh.triangles.resize(3, static_cast<Eigen::Index>(triangles.size()));
    for (std::size_t f = 0; f < triangles.size(); ++f) mesh.triangles.col(static_cast<Eigen::Index>(f)) = triangles[f];
    return mesh;
  }
};

/// A block whose top is the height field z = height(x, y) over [x0, x1] x [y0, y1] (grid of
/// nx x ny cells) and whose sides go down to the table.
TriangleMesh HeightFieldBlock(double x0, double x1, double y0, double y1, int nx, int ny,
                              const std::function<double(double, double)>& height, double table_z) {
  MeshBuilder builder;
  auto index = [nx](int i, int j) { return i * (nx + 1) + j; };  // row i along y, column j along x
  for (int i = 0; i <= ny; ++i) {
    for (int j = 0; j <= nx; ++j) {
      const double x = x0 + (x1 - x0) * j / nx;
      const double y = y0 + (y1 - y0) * i / ny;
      builder.Add({x, y, height(x, y)});
    }
  }
  for (int i = 0; i < ny; ++i) {
    for (int j = 0; j < nx; ++j) {
      const int a = index(i, j), b = index(i, j + 1), c = index(i + 1, j), d = index(i + 1, j + 1);
      builder.Triangle(a, b, d);
      builder.Triangle(a, d, c);
    }
  }
  std::vector<int> loop;  // counter-clockwise from above
  for (int j = 0; j < nx; ++j) loop.push_back(index(0, j));
  for (int i = 0; i < ny; ++i) loop.push_back(index(i, nx));
  for (int j = nx; j > 0; --j) loop.push_back(index(ny, j));
  for (int i = ny; i > 0; --i) loop.push_back(index(i, 0));
  builder.Skirt(loop, table_z);
  return builder.Build();
}

/// Point at arc length fraction s in [0, 1) along a rounded rectangle (half sizes a, b,
/// corner radius r), counter-clockwise from (a, 0).
Eigen::Vector2d RoundedRectangle(double a, double b, double r, double s) {
  const double straight_x = 2.0 * (a - r);  // segments parallel to x
  const double straight_y = 2.0 * (b - r);
  const double arc = 0.5 * kPi * r;
  const double perimeter = 2.0 * (straight_x + straight_y) + 4.0 * arc;
  double d = s * perimeter;
  // Start in the middle of the right side, going up (+y).
  const double segments[8] = {straight_y / 2, arc, straight_x, arc, straight_y, arc, straight_x, arc};
  const Eigen::Vector2d corners[4] = {{a - r, b - r}, {-(a - r), b - r}, {-(a - r), -(b - r)}, {a - r, -(b - r)}};
  int segment = 0;
  while (segment < 8 && d > segments[segment]) {
    d -= segments[segment];
    ++segment;
  }
  switch (segment) {
    case 0: return {a, d};
    case 1: case 3: case 5: case 7: {
      const int corner = segment / 2;
      const double angle = corner * 0.5 * kPi + d / r;
      return corners[corner] + r * Eigen::Vector2d(std::cos(angle), std::sin(angle));
    }
    case 2: return {(a - r) - d, b};
    case 4: return {-a, (b - r) - d};
    case 6: return {-(a - r) + d, -b};
    default: return {a, -(b - r) + std::min(d, straight_y / 2)};
  }
}

}  // namespace

SceneGeometry MirrorScene() {
  // Mirror glass: z = z_apex - u^2 / (2 R_u) - v^2 / (2 R_v) - c4 v^4 (concave height field,
  // so the shell bulges up: convex), u = x - center_x, v = y - center_y, long axis along y.
  constexpr double kCenterX = 0.356, kCenterY = -0.02;  // [m]
  constexpr double kHalfX = 0.06, kHalfY = 0.10, kCornerRadius = 0.035;  // 0.12 x 0.20 m outline
  constexpr double kRadiusU = 0.25, kRadiusV = 0.45, kQuartic = 2.0;  // [m], [m], [1/m^3]
  constexpr double kThickness = 0.040;  // [m] housing height under the apex
  auto relative = [](double u, double v) { return -u * u / (2 * kRadiusU) - v * v / (2 * kRadiusV) - kQuartic * v * v * v * v; };
  // The apex height puts the paper's target exactly on the analytic face.
  const double z_apex = kPaperTarget.z() - relative(kPaperTarget.x() - kCenterX, kPaperTarget.y() - kCenterY);
  const double table_z = z_apex - kThickness;

  constexpr int kRings = 36, kBoundary = 192;
  MeshBuilder builder;
  const int center = builder.Add({kCenterX, kCenterY, z_apex});
  std::vector<Eigen::Vector2d> outline(kBoundary);
  for (int j = 0; j < kBoundary; ++j) outline[j] = RoundedRectangle(kHalfX, kHalfY, kCornerRadius, double(j) / kBoundary);
  auto ring_index = [&](int k, int j) { return center + 1 + (k - 1) * kBoundary + (j % kBoundary); };
  for (int k = 1; k <= kRings; ++k) {
    const double scale = double(k) / kRings;
    for (int j = 0; j < kBoundary; ++j) {
      const Eigen::Vector2d uv = scale * outline[j];
      builder.Add({kCenterX + uv.x(), kCenterY + uv.y(), z_apex + relative(uv.x(), uv.y())});
    }
  }
  for (int j = 0; j < kBoundary; ++j) builder.Triangle(center, ring_index(1, j), ring_index(1, j + 1));
  for (int k = 1; k < kRings; ++k) {
    for (int j = 0; j < kBoundary; ++j) {
      builder.Triangle(ring_index(k, j), ring_index(k + 1, j), ring_index(k + 1, j + 1));
      builder.Triangle(ring_index(k, j), ring_index(k + 1, j + 1), ring_index(k, j + 1));
    }
  }
  std::vector<int> rim;
  for (int j = 0; j < kBoundary; ++j) rim.push_back(ring_index(kRings, j));
  builder.Skirt(rim, table_z);

  SceneGeometry scene;
  scene.name = "mirror";
  scene.workpiece = builder.Build();
  scene.table_z_m = table_z;
  scene.look_at = {kCenterX, kCenterY, z_apex - 0.01};
  scene.extra = {{"paper_target_m", {kPaperTarget.x(), kPaperTarget.y(), kPaperTarget.z()}},
                 {"paper_start_m", {kPaperStart.x(), kPaperStart.y(), kPaperStart.z()}},
                 {"outline_m", {2 * kHalfX, 2 * kHalfY}},
                 {"corner_radius_m", kCornerRadius},
                 {"apex_m", {kCenterX, kCenterY, z_apex}},
                 {"face", "z = z_apex - u^2/(2*0.25) - v^2/(2*0.45) - 2*v^4, u = x - 0.356, v = y + 0.02"}};
  return scene;
}

SceneGeometry PlaneScene() {
  constexpr double kTableZ = 0.28, kCenterX = 0.356, kCenterY = -0.02;
  constexpr double kTiltDeg = 15.0, kBaseHeight = 0.03;
  const double slope = std::tan(kTiltDeg * kPi / 180.0);
  auto height = [&](double x, double /*y*/) { return kTableZ + kBaseHeight + slope * ((kCenterX + 0.09) - x); };
  SceneGeometry scene;
  scene.name = "plane";
  scene.workpiece = HeightFieldBlock(kCenterX - 0.09, kCenterX + 0.09, kCenterY - 0.12, kCenterY + 0.12, 18, 24, height, kTableZ);
  scene.table_z_m = kTableZ;
  scene.look_at = {kCenterX, kCenterY, height(kCenterX, kCenterY)};
  const Eigen::Vector3d normal = Eigen::Vector3d(slope, 0.0, 1.0).normalized();
  scene.extra = {{"plate_normal", {normal.x(), normal.y(), normal.z()}}, {"tilt_deg", kTiltDeg}};
  return scene;
}

SceneGeometry WaveScene() {
  constexpr double kTableZ = 0.28, kCenterX = 0.356, kCenterY = -0.02;
  constexpr double kAmplitude = 0.012, kWavelength = 0.12, kBaseHeight = 0.04;
  auto height = [&](double x, double y) {
    return kTableZ + kBaseHeight + kAmplitude * std::sin(2 * kPi * (x - kCenterX) / kWavelength) *
                                       std::cos(2 * kPi * (y - kCenterY) / kWavelength);
  };
  SceneGeometry scene;
  scene.name = "wave";
  scene.workpiece = HeightFieldBlock(kCenterX - 0.09, kCenterX + 0.09, kCenterY - 0.12, kCenterY + 0.12, 180, 240, height, kTableZ);
  scene.table_z_m = kTableZ;
  scene.look_at = {kCenterX, kCenterY, kTableZ + kBaseHeight};
  scene.extra = {{"face", "z = table + 0.04 + 0.012 sin(2 pi (x - 0.356) / 0.12) cos(2 pi (y + 0.02) / 0.12)"}};
  return scene;
}

namespace {

// The rotation taking the mesh's `up` axis to +z.
Eigen::Matrix3d UpRotation(const std::string& up) {
  // auto keeps the mesh's pose: a mean normal pointing down only turns the winding (below).
  if (up == "auto") return Eigen::Matrix3d::Identity();
  const double sign = up[0] == '-' ? -1.0 : 1.0;
  const char name = up.back();
  const Eigen::Vector3d axis =
      sign * (name == 'x' ? Eigen::Vector3d::UnitX() : name == 'y' ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ());
  return Eigen::Quaterniond::FromTwoVectors(axis, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

}  // namespace

SceneGeometry MeshFileScene(const std::filesystem::path& path, const MeshPlacement& placement) {
  placement.Validate();
  TriangleMesh mesh = ReadMeshPly(path);
  const auto mean_normal = [&mesh] {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
      const Eigen::Vector3d a = mesh.vertices.col(mesh.triangles(0, f));
      mean += (mesh.vertices.col(mesh.triangles(1, f)) - a).cross(mesh.vertices.col(mesh.triangles(2, f)) - a);
    }
    return mean;
  };
  const Eigen::Matrix3d R = Eigen::AngleAxisd(placement.yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()) *
                            UpRotation(placement.up);
  const Eigen::Vector3d centre = 0.5 * (mesh.vertices.rowwise().minCoeff() + mesh.vertices.rowwise().maxCoeff());
  mesh.vertices = ((R * (mesh.vertices.colwise() - centre)) * placement.scale).colwise() + centre;
  // Orient: the area-weighted mean normal must point up (the camera looks from above).
  const Eigen::Vector3d mean = mean_normal();
  if (mean.z() < 0.0) mesh.triangles.row(1).swap(mesh.triangles.row(2));
  const Eigen::Vector3d lo = mesh.vertices.rowwise().minCoeff();
  const Eigen::Vector3d hi = mesh.vertices.rowwise().maxCoeff();
  const Eigen::Vector3d extent = hi - lo;
  if (!(extent.maxCoeff() >= 1e-3) || extent.maxCoeff() > 3.0) {
    throw InputError(fmt::format("{}: placed mesh spans {:.4f} x {:.4f} x {:.4f} m (expected a workpiece in metres, "
                                 "between 1 mm and 3 m across: see the mesh scale)",
                                 path.string(), extent.x(), extent.y(), extent.z()));
  }
  constexpr double kTableZ = 0.0;
  const Eigen::Vector3d target(0.40, 0.0, kTableZ);
  const Eigen::Vector3d shift(target.x() - 0.5 * (lo.x() + hi.x()), target.y() - 0.5 * (lo.y() + hi.y()), kTableZ - lo.z());
  mesh.vertices.colwise() += shift;
  nlohmann::json rotation = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rotation.push_back(R(i, j));
  }
  SceneGeometry scene;
  scene.name = "mesh";
  scene.workpiece = std::move(mesh);
  scene.table_z_m = kTableZ;
  scene.look_at = {target.x(), target.y(), kTableZ + 0.5 * extent.z()};
  // Placed vertex = R (v - centre) scale + centre + translation.
  scene.extra = {{"source_mesh", path.filename().string()},
                 {"up", placement.up},
                 {"yaw_deg", placement.yaw_deg},
                 {"scale", placement.scale},
                 {"rotation_row_major", rotation},
                 {"centre_m", {centre.x(), centre.y(), centre.z()}},
                 {"translation_m", {shift.x(), shift.y(), shift.z()}},
                 {"winding_flipped", mean.z() < 0.0}};
  return scene;
}

SceneGeometry MakeScene(const SynthOptions& options) {
  if (options.scene == "mirror") return MirrorScene();
  if (options.scene == "plane") return PlaneScene();
  if (options.scene == "wave") return WaveScene();
  if (options.scene == "mesh") {
    if (options.mesh_path.empty()) throw InputError("synth: scene 'mesh' needs a mesh file (--mesh FILE)");
    return MeshFileScene(options.mesh_path, options.mesh);
  }
  throw InputError(fmt::format("synth: unknown scene '{}' (expected mirror, plane, wave, or --mesh FILE)", options.scene));
}

}  // namespace glide::synth
