#include "apps/pipeline/region_setup.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "io/capture.h"
#include "io/csv_table.h"
#include "io/error.h"
#include "surface/point_grid.h"

namespace glide {

std::vector<Eigen::Vector2d> ReadPolygonCsv(const std::filesystem::path& path) {
  const internal::CsvTable table = internal::ReadNumericCsv(path, {"u", "v"}, /*exact=*/true);
  if (table.rows < 3) {
    throw InputError(fmt::format("{}: {} polygon vertices; expected at least 3 (u,v in depth-image pixels)",
                                 path.string(), table.rows));
  }
  std::vector<Eigen::Vector2d> polygon(table.rows);
  for (std::size_t r = 0; r < table.rows; ++r) polygon[r] = {table.at(r, 0), table.at(r, 1)};
  return polygon;
}

bool PolygonContains(const std::vector<Eigen::Vector2d>& polygon, const Eigen::Vector2d& uv) {
  bool inside = false;
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const Eigen::Vector2d& a = polygon[i];
    const Eigen::Vector2d& b = polygon[j];
    if ((a.y() > uv.y()) != (b.y() > uv.y()) &&
        uv.x() < (b.x() - a.x()) * (uv.y() - a.y()) / (b.y() - a.y()) + a.x()) {
      inside = !inside;
    }
  }
  return inside;
}

RegionSpec ResolveRegion(const std::string& text, const std::string& what,
                         const std::optional<std::filesystem::path>& capture, double tool_radius) {
  RegionSpec spec = ParseRegion(text, what);
  if (spec.kind != RegionKind::kPolygon) return spec;
  if (!capture) {
    throw InputError(fmt::format("{} {}: a polygon is drawn in a capture's depth image; give the capture (--capture)",
                                 what, text));
  }
  const std::filesystem::path file = text.substr(text.find(':') + 1);
  auto polygon = std::make_shared<const std::vector<Eigen::Vector2d>>(ReadPolygonCsv(file));
  const CameraIntrinsics camera = ReadCameraJson(*capture / "camera.json");
  const std::filesystem::path extrinsics = *capture / "extrinsics.json";
  if (!std::filesystem::exists(extrinsics)) {
    throw InputError(fmt::format("{} {}: {} is missing: a polygon needs the camera's pose in the base frame", what,
                                 text, extrinsics.string()));
  }
  const Eigen::Isometry3d T_camera_base = ReadExtrinsicsJson(extrinsics).inverse();
  const Eigen::Vector3d camera_origin = T_camera_base.inverse().translation();
  spec.contains = [polygon, camera, T_camera_base, camera_origin, tool_radius](const Eigen::Vector3d& x,
                                                                               const Eigen::Vector3d& n) {
    const Eigen::Vector3d surface = x - tool_radius * n;
    if (n.dot(camera_origin - surface) <= 0.0) return false;  // faces away from the camera
    const Eigen::Vector2d uv = ProjectPoint(camera, T_camera_base * surface);
    return uv.allFinite() && PolygonContains(*polygon, uv);
  };
  return spec;
}

void RestrictToSeenFace(RegionSpec& spec, Eigen::Matrix3Xd face_points, double tool_radius) {
  constexpr double kReach = 0.003;  // [m] a few of the cloud's point spacings
  auto points = std::make_shared<const Eigen::Matrix3Xd>(std::move(face_points));
  auto grid = std::make_shared<const internal::PointGrid>(*points, kReach);
  spec.contains = [points, grid, tool_radius](const Eigen::Vector3d& x, const Eigen::Vector3d& n) {
    return !grid->Within(x - tool_radius * n, kReach).empty();
  };
}

RegionProgram PlanRegion(const DistanceField& field, const Eigen::Vector3d& seed, const RegionSpec& spec,
                         const CoverageOptions& coverage) {
  SurfaceRegion region = SampleRegion(FieldQueryOf(field), seed, spec, coverage);
  if (region.clipped_fraction() > 0.0) {
    spdlog::warn("region {}: {:.1f} % of it lies outside the field's trusted surface and is left out (clipped to what "
                 "the capture saw)",
                 spec.text, 100.0 * region.clipped_fraction());
  }
  CoveragePath path = PlanCoveragePath(FieldQueryOf(field), region, coverage);
  spdlog::info("region {}: {} {} passes, {:.3f} m of path ({:.3f} m on passes)", spec.text, path.passes,
               ToString(coverage.pattern), path.length(), path.pass_length_m);
  return {std::move(region), std::move(path)};
}

Eigen::Matrix3Xd PlannedContacts(const std::vector<TrajectorySample>& samples) {
  std::vector<Eigen::Index> keep;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (samples[i].phase == TrajectoryPhase::kContact || samples[i].phase == TrajectoryPhase::kTurn) {
      keep.push_back(static_cast<Eigen::Index>(i));
    }
  }
  Eigen::Matrix3Xd out(3, static_cast<Eigen::Index>(keep.size()));
  for (std::size_t k = 0; k < keep.size(); ++k) out.col(static_cast<Eigen::Index>(k)) = samples[static_cast<std::size_t>(keep[k])].x;
  return out;
}

nlohmann::json RegionJson(const RegionProgram& program, const CoverageOptions& coverage) {
  const Eigen::Vector3d& seed = program.region.seed();
  const Eigen::Vector3d& dir = program.path.raster_dir;
  return {{"region", program.region.spec().text},
          {"kind", ToString(program.region.spec().kind)},
          {"pattern", ToString(coverage.pattern)},
          {"footprint_radius_m", coverage.footprint_radius},
          {"stepover_m", coverage.EffectiveStepover()},
          {"seed_m", {seed.x(), seed.y(), seed.z()}},
          {"direction", {dir.x(), dir.y(), dir.z()}},
          {"samples", program.region.inside_count()},
          {"clipped_fraction", program.region.clipped_fraction()},
          {"max_geodesic_m", program.region.max_geodesic()},
          {"passes", program.path.passes},
          {"path_length_m", program.path.length()},
          {"pass_length_m", program.path.pass_length_m}};
}

nlohmann::json CoverageJson(const CoverageMetrics& m) {
  return {{"covered_fraction", m.covered_fraction},
          {"outside_fraction", m.outside_fraction},
          {"dwell_mean_s_per_m2", m.dwell_mean},
          {"dwell_cv", m.dwell_cv},
          {"region_area_m2", m.region_area_m2},
          {"contact_samples", m.contact_samples},
          {"max_abs_distance_m", m.max_abs_distance_m},
          {"max_penetration_m", m.max_penetration_m}};
}

}  // namespace glide
