// The observed space on an analytic scene: a 10 cm square patch at z = 0.3 m seen by a camera
// 0.7 m above it looking straight down, nothing else in view (pixels off the patch have no
// reading). Trusted = the band about the patch, free = between the camera and the patch,
// unknown = behind it, beyond its silhouette, outside the grid. The model file round-trips it.

#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/error.h"
#include "surface/distance_field.h"
#include "surface/field_model.h"
#include "surface/mesh_scene.h"
#include "surface/observed_space.h"

namespace glide {
namespace {

using ::testing::HasSubstr;

constexpr double kPatchZ = 0.3;      // [m]
constexpr double kHalfPatch = 0.05;  // [m]
constexpr double kCameraZ = 1.0;     // [m]

ObservingCamera DownwardCamera() {
  ObservingCamera c;
  c.camera.width = 160;
  c.camera.height = 120;
  c.camera.fx = c.camera.fy = 200.0;
  c.camera.cx = 79.5;
  c.camera.cy = 59.5;
  // Camera z (optical axis) along base -z, camera x along base x, camera y along base -y.
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  c.T_base_camera.linear() = R;
  c.T_base_camera.translation() = Eigen::Vector3d(0.0, 0.0, kCameraZ);
  return c;
}

// The depth frame of the patch: z = 0.7 m where the pixel's ray meets it, 0 elsewhere.
DepthImage PatchDepth(const ObservingCamera& c) {
  DepthImage depth;
  depth.width = c.camera.width;
  depth.height = c.camera.height;
  depth.data.assign(static_cast<std::size_t>(depth.width) * depth.height, 0);
  const double z = kCameraZ - kPatchZ;
  for (int v = 0; v < depth.height; ++v) {
    for (int u = 0; u < depth.width; ++u) {
      const double x = (u - c.camera.cx) / c.camera.fx * z, y = -(v - c.camera.cy) / c.camera.fy * z;
      if (std::abs(x) <= kHalfPatch && std::abs(y) <= kHalfPatch) {
        depth.data[static_cast<std::size_t>(v) * depth.width + u] = static_cast<std::uint16_t>(std::lround(z * 1e3));
      }
    }
  }
  return depth;
}

// Points on the patch every 4 mm, normals +z.
SurfaceCloud PatchPoints() {
  SurfaceCloud cloud;
  std::vector<Eigen::Vector3d> points;
  for (double x = -kHalfPatch + 0.002; x < kHalfPatch; x += 0.004) {
    for (double y = -kHalfPatch + 0.002; y < kHalfPatch; y += 0.004) points.emplace_back(x, y, kPatchZ);
  }
  cloud.points.resize(3, static_cast<Eigen::Index>(points.size()));
  cloud.normals.resize(3, static_cast<Eigen::Index>(points.size()));
  for (std::size_t i = 0; i < points.size(); ++i) {
    cloud.points.col(static_cast<Eigen::Index>(i)) = points[i];
    cloud.normals.col(static_cast<Eigen::Index>(i)) = Eigen::Vector3d::UnitZ();
  }
  cloud.width = static_cast<int>(points.size());
  return cloud;
}

// A one-support-vector field whose domain box spans the scene: x, y in [-0.1, 0.1], z in
// [0.25, 0.45] m. Its values do not matter here.
DistanceField SceneField() {
  TrustedRegion box;
  box.center = Eigen::Vector3d(0.0, 0.0, 0.35);
  box.half_extent = Eigen::Vector3d(0.1, 0.1, 0.1);
  Eigen::Matrix3Xd sv(3, 1);
  sv.col(0) = Eigen::Vector3d(0.0, 0.0, kPatchZ);
  return DistanceField(sv, Eigen::VectorXd::Constant(1, 0.01), 0.05, 0.0, box);
}

class PatchScene : public ::testing::Test {
 protected:
  PatchScene() : camera_(DownwardCamera()), depth_(PatchDepth(camera_)), points_(PatchPoints()), field_(SceneField()) {
    options_.noise_m = 0.001;
  }
  ObservedSpace Build(bool with_camera) const {
    const DepthMap depth = ToDepthMap(depth_, camera_.camera);
    const DepthView view{depth, camera_};
    return BuildObservedSpace(points_, field_, options_, with_camera ? &view : nullptr);
  }
  ObservingCamera camera_;
  DepthImage depth_;
  SurfaceCloud points_;
  DistanceField field_;
  ObservedSpaceOptions options_;
};

TEST_F(PatchScene, CameraRaysMakeTheSpaceBeforeTheSurfaceFreeAndLeaveWhatTheyDidNotReachUnknown) {
  const ObservedSpace space = Build(true);
  EXPECT_TRUE(space.camera().has_value());
  // Within the band of seen surface: trusted, above and below it.
  for (double dz : {0.0, 0.006, -0.006}) {
    EXPECT_EQ(space.Classify(Eigen::Vector3d(0.01, -0.02, kPatchZ + dz)), FieldSpace::kTrusted) << dz;
  }
  // Between the camera and the surface: free, up to the top of the grid.
  for (double z : {0.33, 0.37, 0.44}) {
    EXPECT_EQ(space.Classify(Eigen::Vector3d(0.0, 0.02, z)), FieldSpace::kFree) << z;
  }
  // Behind the surface (beyond the band): unknown.
  for (double z : {0.28, 0.26}) EXPECT_EQ(space.Classify(Eigen::Vector3d(0.0, 0.0, z)), FieldSpace::kUnknown) << z;
  // Beyond the silhouette (no reading there), in front of or level with the patch: unknown.
  for (double z : {kPatchZ, 0.36}) {
    EXPECT_EQ(space.Classify(Eigen::Vector3d(0.08, 0.0, z)), FieldSpace::kUnknown) << z;
  }
  // Outside the grid, and NaN: unknown.
  EXPECT_EQ(space.Classify(Eigen::Vector3d(0.0, 0.0, 0.6)), FieldSpace::kUnknown);
  EXPECT_EQ(space.Classify(Eigen::Vector3d(NAN, 0.0, kPatchZ)), FieldSpace::kUnknown);
  // The counts add up to the grid.
  EXPECT_EQ(space.Count(FieldSpace::kTrusted) + space.Count(FieldSpace::kFree) + space.Count(FieldSpace::kUnknown),
            static_cast<std::int64_t>(space.labels().size()));
}

TEST_F(PatchScene, WithoutACameraTheFreeSpaceIsTheShellAboveTheSurface) {
  const ObservedSpace space = Build(false);
  EXPECT_FALSE(space.camera().has_value());
  EXPECT_EQ(space.Classify(Eigen::Vector3d(0.0, 0.0, kPatchZ)), FieldSpace::kTrusted);
  EXPECT_EQ(space.Classify(Eigen::Vector3d(0.0, 0.0, 0.35)), FieldSpace::kFree);
  EXPECT_EQ(space.Classify(Eigen::Vector3d(0.0, 0.0, 0.395)), FieldSpace::kFree);   // 9.5 cm above
  EXPECT_EQ(space.Classify(Eigen::Vector3d(0.0, 0.0, 0.43)), FieldSpace::kUnknown);  // past the 10 cm shell
  EXPECT_EQ(space.Classify(Eigen::Vector3d(0.0, 0.0, 0.27)), FieldSpace::kUnknown);  // behind
  EXPECT_EQ(space.Classify(Eigen::Vector3d(0.08, 0.0, 0.35)), FieldSpace::kUnknown);  // beside the patch
}

TEST_F(PatchScene, TheFieldReportsTheSpaceAndUnknownSpaceAsOutsideItsTrustedRegion) {
  DistanceField field = field_;
  EXPECT_EQ(field.Space(Eigen::Vector3d(0.0, 0.0, 0.27)), FieldSpace::kTrusted);  // no observed space: the box
  field.SetObservedSpace(std::make_shared<const ObservedSpace>(Build(true)));
  const FieldSample behind = field.Evaluate(Eigen::Vector3d(0.0, 0.0, 0.27));
  EXPECT_EQ(behind.space, FieldSpace::kUnknown);
  EXPECT_EQ(behind.status, FieldStatus::kOutsideTrustedRegion);
  const FieldSample above = field.Evaluate(Eigen::Vector3d(0.0, 0.0, 0.37));
  EXPECT_EQ(above.space, FieldSpace::kFree);
  EXPECT_NE(above.status, FieldStatus::kOutsideTrustedRegion);
  EXPECT_EQ(field.Evaluate(Eigen::Vector3d(0.0, 0.0, kPatchZ)).space, FieldSpace::kTrusted);
  // The grid reaches past the domain box's corners only as far as the box: outside it, unknown.
  EXPECT_EQ(field.Space(Eigen::Vector3d(0.0, 0.0, 0.47)), FieldSpace::kUnknown);
}

TEST_F(PatchScene, TheModelFileRoundTripsTheObservedSpaceAndAVersion3ModelStillLoads) {
  FieldFit fit;
  fit.field = field_;
  fit.options = {{"seed", 1}};
  fit.field.SetObservedSpace(std::make_shared<const ObservedSpace>(Build(true)));
  const nlohmann::json doc = FieldModelJson(fit);
  EXPECT_EQ(doc.at("format_version").get<int>(), 4);
  const FieldModel loaded = ParseFieldModel(doc, "patch.model");
  ASSERT_NE(loaded.field.observed_space(), nullptr);
  const ObservedSpace& a = *fit.field.observed_space();
  const ObservedSpace& b = *loaded.field.observed_space();
  EXPECT_EQ(a.labels(), b.labels());
  EXPECT_EQ(a.dims(), b.dims());
  EXPECT_DOUBLE_EQ(a.voxel(), b.voxel());
  EXPECT_TRUE(a.origin() == b.origin());
  ASSERT_TRUE(b.camera().has_value());
  EXPECT_TRUE(b.camera()->T_base_camera.matrix() == a.camera()->T_base_camera.matrix());
  EXPECT_DOUBLE_EQ(b.camera()->camera.fx, 200.0);
  EXPECT_FALSE(loaded.metadata.at("observed_space").contains("runs"));  // metadata keeps the summary only

  nlohmann::json v3 = doc;
  v3["format_version"] = 3;
  v3.erase("observed_space");
  const FieldModel old = ParseFieldModel(v3, "v3.model");
  EXPECT_EQ(old.field.observed_space(), nullptr);
  EXPECT_EQ(old.field.Space(Eigen::Vector3d(0.0, 0.0, 0.27)), FieldSpace::kTrusted);

  nlohmann::json none = doc;
  none["observed_space"] = nullptr;
  EXPECT_EQ(ParseFieldModel(none, "none.model").field.observed_space(), nullptr);
}

TEST_F(PatchScene, ACorruptObservedSpaceIsAClearErrorNamingTheKey) {
  FieldFit fit;
  fit.field = field_;
  fit.options = {{"seed", 1}};
  fit.field.SetObservedSpace(std::make_shared<const ObservedSpace>(Build(false)));
  const nlohmann::json doc = FieldModelJson(fit);
  const auto expect_error = [&](const auto& edit, const char* message) {
    nlohmann::json bad = doc;
    edit(bad.at("observed_space"));
    try {
      (void)ParseFieldModel(bad, "bad.model");
      FAIL() << "accepted: " << message;
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("bad.model"));
      EXPECT_THAT(e.what(), HasSubstr(message));
    }
  };
  expect_error([](nlohmann::json& o) { o["runs"].push_back(2); }, "observed_space.runs");
  expect_error([](nlohmann::json& o) { o["runs"][0] = 8; }, "observed_space.runs[0]");
  expect_error([](nlohmann::json& o) { o["runs"][1] = 0; }, "observed_space.runs[1]");
  expect_error([](nlohmann::json& o) { o["dims"][0] = 0; }, "observed_space.dims[0]");
  expect_error([](nlohmann::json& o) { o["voxel_m"] = -1.0; }, "voxel");
  expect_error([](nlohmann::json& o) { o.erase("runs"); }, "runs");
}

TEST(ObservedSpaceOptions, BadValuesAreErrorsNamingTheOption) {
  ObservedSpaceOptions o;
  o.band_m = 0.0;
  EXPECT_THROW(o.Validate(), InputError);
  o = {};
  o.voxel_m = NAN;
  try {
    o.Validate();
    FAIL() << "NaN voxel accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("voxel_m"));
  }
}

TEST(VisibleFromCamera, APointHiddenBehindAnotherSurfaceIsNotVisible) {
  // Two parallel squares, the near one at z = 0.3 over x, y in [-0.02, 0.02], the far one at z = 0.2.
  TriangleMesh mesh;
  mesh.vertices.resize(3, 8);
  mesh.vertices << -0.02, 0.02, 0.02, -0.02, -0.1, 0.1, 0.1, -0.1,  //
      -0.02, -0.02, 0.02, 0.02, -0.1, -0.1, 0.1, 0.1,             //
      0.3, 0.3, 0.3, 0.3, 0.2, 0.2, 0.2, 0.2;
  mesh.triangles.resize(3, 4);
  mesh.triangles << 0, 0, 4, 4, 1, 2, 5, 6, 2, 3, 6, 7;
  const MeshScene scene(mesh, "two squares");
  Eigen::Matrix3Xd points(3, 4);
  points << 0.0, 0.0, 0.05, 0.5, 0.0, 0.0, 0.0, 0.0, 0.3, 0.2, 0.2, 0.2;
  const std::vector<bool> visible = VisibleFromCamera(DownwardCamera(), scene, points, 0.002);
  EXPECT_TRUE(visible[0]);   // on the near square
  EXPECT_FALSE(visible[1]);  // on the far square, behind the near one
  EXPECT_TRUE(visible[2]);   // on the far square, in the clear
  EXPECT_FALSE(visible[3]);  // outside the image
}

}  // namespace
}  // namespace glide
