// Rendering, the time-of-flight noise model, taught contacts and the capture writer of
// `glide synth`.

#include "apps/synth/synth.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include <fmt/format.h>

#include "io/atomic_file.h"
#include "io/error.h"
#include "io/formats.h"
#include "io/version.h"
#include "surface/mesh_scene.h"

namespace glide::synth {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

TriangleMesh TableMesh(const Eigen::Vector3d& center, double half, double z) {
  TriangleMesh table;
  table.vertices.resize(3, 4);
  table.vertices.col(0) = Eigen::Vector3d(center.x() - half, center.y() - half, z);
  table.vertices.col(1) = Eigen::Vector3d(center.x() + half, center.y() - half, z);
  table.vertices.col(2) = Eigen::Vector3d(center.x() + half, center.y() + half, z);
  table.vertices.col(3) = Eigen::Vector3d(center.x() - half, center.y() + half, z);
  table.triangles.resize(3, 2);
  table.triangles.col(0) = Eigen::Vector3i(0, 1, 2);
  table.triangles.col(1) = Eigen::Vector3i(0, 2, 3);
  return table;
}

TriangleMesh Concatenate(const TriangleMesh& first, const TriangleMesh& second) {
  TriangleMesh joined;
  joined.vertices.resize(3, first.vertices.cols() + second.vertices.cols());
  joined.vertices << first.vertices, second.vertices;
  joined.triangles.resize(3, first.triangles.cols() + second.triangles.cols());
  joined.triangles << first.triangles, (second.triangles.array() + static_cast<int>(first.vertices.cols())).matrix();
  return joined;
}

/// A unit vector near `n`: n tilted by a Gaussian angle of std `sigma_rad` in a random direction.
Eigen::Vector3d Perturb(const Eigen::Vector3d& n, double sigma_rad, std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0.0, sigma_rad);
  const Eigen::Vector3d helper = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d t1 = n.cross(helper).normalized();
  const Eigen::Vector3d t2 = n.cross(t1);
  return (n + gauss(rng) * t1 + gauss(rng) * t2).normalized();
}

void Render(const SynthOptions& options, const MeshScene& scene, int workpiece_triangles, SynthCapture& capture) {
  const CameraIntrinsics& camera = capture.camera;
  const int width = camera.width, height = camera.height;
  const auto n_pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  const Eigen::Matrix2Xd rays = PixelRays(camera);  // (x/z, y/z) per pixel, through the distortion
  const Eigen::Matrix3d R = capture.T_base_camera.linear();
  const Eigen::Vector3d origin = capture.T_base_camera.translation();
  Eigen::Matrix3Xd origins(3, static_cast<Eigen::Index>(n_pixels));
  Eigen::Matrix3Xd directions(3, static_cast<Eigen::Index>(n_pixels));
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(n_pixels); ++i) {
    origins.col(i) = origin;
    // Camera-frame direction (x/z, y/z, 1): the hit's ray parameter is the depth z itself.
    directions.col(i) = R * Eigen::Vector3d(rays(0, i), rays(1, i), 1.0);
  }
  std::vector<std::optional<RayHit>> hits;
  scene.IntersectBatch(origins, directions, hits);

  capture.ideal_z.assign(n_pixels, kNaN);
  capture.sigma.assign(n_pixels, 0.0F);
  capture.label.assign(n_pixels, kLabelNone);
  capture.flags.assign(n_pixels, 0);
  std::vector<double> cos_incidence(n_pixels, 0.0);
  for (std::size_t i = 0; i < n_pixels; ++i) {
    if (!hits[i]) continue;
    capture.ideal_z[i] = static_cast<float>(hits[i]->t);
    capture.label[i] = hits[i]->triangle < workpiece_triangles ? kLabelWorkpiece : kLabelTable;
    const Eigen::Vector3d d = directions.col(static_cast<Eigen::Index>(i)).normalized();
    cos_incidence[i] = std::abs(hits[i]->normal.dot(d));
  }

  const NoiseOptions& noise = options.noise;
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::vector<double> z(n_pixels, 0.0);
  for (std::size_t i = 0; i < n_pixels; ++i) z[i] = std::isnan(capture.ideal_z[i]) ? 0.0 : capture.ideal_z[i];

  // Flying pixels: a ToF pixel straddling a depth edge mixes the returns of both sides.
  if (noise.enabled) {
    std::vector<double> mixed = z;
    for (int v = 0; v < height; ++v) {
      for (int u = 0; u < width; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * width + u;
        if (z[i] <= 0.0) continue;
        double other = 0.0, jump = noise.edge_jump_m;  // the neighbour across the largest step
        const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
        for (int k = 0; k < 4; ++k) {
          const int uu = u + du[k], vv = v + dv[k];
          if (uu < 0 || vv < 0 || uu >= width || vv >= height) continue;
          const double zn = z[static_cast<std::size_t>(vv) * width + uu];
          if (zn > 0.0 && std::abs(zn - z[i]) > jump) {
            jump = std::abs(zn - z[i]);
            other = zn;
          }
        }
        if (other <= 0.0) continue;
        if (uniform(rng) >= noise.flying_pixel_rate) continue;
        const double w = 0.15 + 0.7 * uniform(rng);
        mixed[i] = (1.0 - w) * z[i] + w * other;
        capture.flags[i] |= kPixelFlying;
      }
    }
    z = std::move(mixed);
  }

  // Frames: independent noise and dropouts over the same scene (and the same mixed pixels,
  // which belong to the geometry); the generator runs on, so frame 0 is the one-frame capture.
  capture.frames.assign(static_cast<std::size_t>(options.frames), DepthImage{width, height, {}});
  for (std::size_t f = 0; f < capture.frames.size(); ++f) {
    DepthImage& frame = capture.frames[f];
    frame.data.assign(n_pixels, 0);
    const bool first = f == 0;  // flags and sigma describe the first frame
    for (std::size_t i = 0; i < n_pixels; ++i) {
      if (z[i] <= 0.0) continue;
      double depth = z[i];
      if (noise.enabled) {
        const double cosine = std::max(cos_incidence[i], 1e-6);
        if (cosine < std::cos(noise.max_incidence_deg * kDeg)) {
          if (first) capture.flags[i] |= kPixelGrazing;
          continue;
        }
        if (uniform(rng) < noise.dropout_rate) {
          if (first) capture.flags[i] |= kPixelDropout;
          continue;
        }
        const double tan2 = (1.0 - cosine * cosine) / (cosine * cosine);
        const double ratio = depth / noise.reference_depth_m;
        const double sigma =
            std::min(noise.sigma_max_m, noise.sigma_ref_m * ratio * ratio * (1.0 + noise.incidence_gain * tan2));
        if (first) capture.sigma[i] = static_cast<float>(sigma);
        // The range along the ray is what ToF measures: noise on the range, then back to z.
        const double ray_scale = directions.col(static_cast<Eigen::Index>(i)).norm();
        const double range = depth * ray_scale + sigma * gauss(rng);
        depth = range / ray_scale;
      }
      if (depth < noise.min_depth_m || depth > noise.max_depth_m) {
        if (first) capture.flags[i] |= kPixelOutOfRange;
        continue;
      }
      const double units = std::round(depth / camera.depth_scale);
      frame.data[i] = static_cast<std::uint16_t>(std::clamp(units, 1.0, 65535.0));
    }
  }
}

void TeachContacts(const SynthOptions& options, SynthCapture& capture) {
  const ContactOptions& o = options.contacts;
  const MeshScene workpiece(capture.scene.workpiece, "workpiece");
  const Eigen::Matrix3Xd& face_normals = workpiece.face_normals();
  const double min_nz = std::cos(o.max_slope_deg * kDeg);
  // Footprint of the face (triangles facing up).
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = Eigen::Vector3d::Constant(-1e30);
  const TriangleMesh& mesh = capture.scene.workpiece;
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    if (face_normals(2, f) < min_nz) continue;
    for (int k = 0; k < 3; ++k) {
      lo = lo.cwiseMin(mesh.vertices.col(mesh.triangles(k, f)));
      hi = hi.cwiseMax(mesh.vertices.col(mesh.triangles(k, f)));
    }
  }
  if (!(hi.x() > lo.x())) return;  // no face: no contacts
  std::mt19937_64 rng(options.seed ^ 0x9E3779B97F4A7C15ULL);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const double dt = o.sample_spacing_m / o.speed_m_s;
  double t = 0.0;
  const Eigen::Vector3d down(0.0, 0.0, -1.0);
  auto surface_at = [&](double x, double y) -> std::optional<RayHit> {
    auto hit = workpiece.Intersect({x, y, hi.z() + 0.1}, down);
    if (!hit || hit->normal.z() < min_nz) return std::nullopt;
    return hit;
  };
  auto push = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& f, bool touching) {
    if (static_cast<int>(capture.contacts.size()) >= o.max_rows) return;
    capture.contacts.push_back({t, p, f});
    capture.in_contact.push_back(touching ? 1 : 0);
    t += dt;
  };
  auto free_force = [&]() { return Eigen::Vector3d(0.03 * gauss(rng), 0.03 * gauss(rng), 0.03 * gauss(rng)); };
  std::optional<Eigen::Vector3d> last_lifted;
  const double span_x = hi.x() - lo.x() - 2.0 * o.edge_margin_m;
  const int strokes = std::max(1, static_cast<int>(std::floor(span_x / o.stroke_spacing_m)) + 1);
  for (int s = 0; s < strokes; ++s) {
    const double x_stroke = lo.x() + o.edge_margin_m + (strokes == 1 ? 0.5 * span_x : s * span_x / (strokes - 1));
    const bool forward = s % 2 == 0;
    const double phase = 2.0 * kPi * uniform(rng);
    const double wobble = 0.002 * uniform(rng);
    std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> stroke;  // surface point, normal
    const int samples = static_cast<int>((hi.y() - lo.y()) / o.sample_spacing_m);
    for (int k = 0; k <= samples; ++k) {
      const double y = forward ? lo.y() + k * o.sample_spacing_m : hi.y() - k * o.sample_spacing_m;
      const double x = x_stroke + wobble * std::sin(2.0 * kPi * y / 0.07 + phase);
      const auto hit = surface_at(x, y);
      // Keep inside the face by the margin: the neighbours along the stroke must be on it too.
      if (!hit || !surface_at(x, y - o.edge_margin_m) || !surface_at(x, y + o.edge_margin_m) ||
          !surface_at(x - o.edge_margin_m, y) || !surface_at(x + o.edge_margin_m, y)) {
        continue;
      }
      stroke.emplace_back(hit->point, hit->normal);
    }
    if (stroke.size() < 3) continue;
    const Eigen::Vector3d first_lifted = stroke.front().first + (o.tool_radius_m + o.lift_m) * stroke.front().second;
    // Out of contact: travel from the last stroke's lift to above this stroke's start.
    if (last_lifted) {
      for (int k = 1; k <= 4; ++k) push(*last_lifted + (first_lifted - *last_lifted) * (k / 4.0), free_force(), false);
    } else {
      push(first_lifted, free_force(), false);
    }
    for (std::size_t k = 0; k < stroke.size(); ++k) {
      const auto& [p, n] = stroke[k];
      const double arc = static_cast<double>(k) * o.sample_spacing_m;
      const double mid = 0.5 * (o.force_min_N + o.force_max_N);
      const double swing = 0.35 * (o.force_max_N - o.force_min_N);
      const double magnitude = std::clamp(mid + swing * std::sin(2.0 * kPi * arc / 0.15 + phase) + o.force_noise_N * gauss(rng),
                                          o.force_min_N, o.force_max_N);
      const Eigen::Vector3d direction = Perturb(n, o.direction_noise_deg * kDeg, rng);
      push(p + o.tool_radius_m * n, magnitude * direction, true);
    }
    last_lifted = stroke.back().first + (o.tool_radius_m + o.lift_m) * stroke.back().second;
    push(*last_lifted, free_force(), false);
  }
}

}  // namespace

CameraIntrinsics KinectV2Intrinsics(bool with_distortion) {
  // iai_kinect2 calibration of device 196605135147 (its calib_ir.yaml, published with the
  // iai_kinect2 driver).
  CameraIntrinsics camera;
  camera.width = 512;
  camera.height = 424;
  camera.fx = 366.94757270064110;
  camera.fy = 364.79117165721783;
  camera.cx = 242.98551682775121;
  camera.cy = 207.69853575457685;
  camera.depth_scale = 0.001;
  if (with_distortion) {
    camera.distortion = std::array<double, 5>{0.096558110377123016, -0.28298244017989416, 0.00015889951609432634,
                                              -0.00050751483524871712, 0.10523948765859192};
  }
  return camera;
}

Eigen::Isometry3d PlaceCamera(const CameraPlacement& placement, const Eigen::Vector3d& look_at) {
  const double el = placement.elevation_deg * kDeg, az = placement.azimuth_deg * kDeg;
  const Eigen::Vector3d position =
      look_at + placement.distance_m * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  const Eigen::Vector3d z_axis = (look_at - position).normalized();
  const Eigen::Vector3d x_axis = z_axis.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y_axis = z_axis.cross(x_axis);
  Eigen::Isometry3d T_base_camera = Eigen::Isometry3d::Identity();
  T_base_camera.linear() << x_axis, y_axis, z_axis;
  T_base_camera.translation() = position;
  return T_base_camera;
}

SynthCapture Synthesize(const SynthOptions& options) {
  options.Validate();
  return Synthesize(options, MakeScene(options));
}

SynthCapture Synthesize(const SynthOptions& options, SceneGeometry scene) {
  options.Validate();
  SynthCapture capture;
  capture.scene = std::move(scene);
  capture.camera = KinectV2Intrinsics(options.distortion);
  // Large workpieces: back off so the whole part is in view (Kinect V2: 70 x 60 deg).
  CameraPlacement placement = options.camera;
  const Eigen::Vector3d lo = capture.scene.workpiece.vertices.rowwise().minCoeff();
  const Eigen::Vector3d hi = capture.scene.workpiece.vertices.rowwise().maxCoeff();
  placement.distance_m = std::max(placement.distance_m, 1.2 * (hi - lo).norm());
  capture.T_base_camera = PlaceCamera(placement, capture.scene.look_at);
  capture.table = TableMesh(capture.scene.look_at, options.table_half_size_m, capture.scene.table_z_m);
  const MeshScene world(Concatenate(capture.scene.workpiece, capture.table), "synth scene");
  Render(options, world, static_cast<int>(capture.scene.workpiece.triangles.cols()), capture);
  TeachContacts(options, capture);

  nlohmann::json options_json = options.ToJson();
  options_json["camera"] = placement.ToJson();  // as rendered: the distance raised for large meshes
  capture.scene_json = {
      {"scene", capture.scene.name},
      {"seed", options.seed},
      {"table_plane", {{"normal", {0.0, 0.0, 1.0}}, {"d", -capture.scene.table_z_m},
                       {"convention", "normal . x + d = 0, base frame [m]"}}},
      {"table_z_m", capture.scene.table_z_m},
      {"tool_radius_m", options.contacts.tool_radius_m},
      {"noise", options.noise.ToJson()},
      {"camera_placement", options_json["camera"]},
      {"workpiece", {{"vertices", capture.scene.workpiece.vertices.cols()},
                     {"triangles", capture.scene.workpiece.triangles.cols()},
                     {"bbox_min_m", {lo.x(), lo.y(), lo.z()}},
                     {"bbox_max_m", {hi.x(), hi.y(), hi.z()}}}},
      {"contacts", {{"rows", capture.contacts.size()},
                    {"in_contact_rows", std::count(capture.in_contact.begin(), capture.in_contact.end(), 1)}}},
      {"details", capture.scene.extra},
      {"provenance", Provenance(options_json, {{"seed", options.seed}})}};
  return capture;
}

namespace {

// `folder` made ready for a capture: created, or an existing folder that is empty unless
// `overwrite`. @throws InputError for a file in the way or a non-empty folder.
void PrepareFolder(const std::filesystem::path& folder, bool overwrite) {
  std::error_code error;
  if (std::filesystem::exists(folder)) {
    if (!std::filesystem::is_directory(folder)) {
      throw InputError(fmt::format("{}: exists and is not a folder (expected a folder for the capture)", folder.string()));
    }
    if (!overwrite && !std::filesystem::is_empty(folder)) {
      throw InputError(fmt::format("{}: folder is not empty (pass --overwrite to replace its capture)", folder.string()));
    }
  } else if (!std::filesystem::create_directories(folder, error) && error) {
    throw Error(fmt::format("{}: cannot create the folder ({})", folder.string(), error.message()));
  }
}

// What belongs to one camera pose: its depth (depth.png, or depth/ for several frames),
// camera.json and the extrinsics it records.
void WriteViewFiles(const std::filesystem::path& folder, const SynthCapture& capture) {
  if (capture.frames.size() == 1) {
    WriteDepthPng(folder / "depth.png", capture.frames.front());
  } else {
    std::filesystem::create_directories(folder / "depth");
    for (std::size_t f = 0; f < capture.frames.size(); ++f) {
      WriteDepthPng(folder / "depth" / fmt::format("{:06d}.png", f), capture.frames[f]);
    }
  }
  WriteCameraJson(folder / "camera.json", capture.camera);
  WriteExtrinsicsJson(folder / "extrinsics.json", capture.recorded_T_base_camera.value_or(capture.T_base_camera));
}

}  // namespace

void WriteCapture(const std::filesystem::path& folder, const SynthCapture& capture, bool overwrite) {
  PrepareFolder(folder, overwrite);
  WriteViewFiles(folder, capture);
  WriteMeshPly(folder / "truth.ply", capture.scene.workpiece);
  WriteContactsCsv(folder / "contacts.csv", capture.contacts);
  WriteFileAtomically(folder / "scene.json", [&](std::ostream& out) { out << capture.scene_json.dump(2) << '\n'; });
}

std::vector<SynthCapture> SynthesizeViews(const SynthOptions& options) {
  options.Validate();
  const SceneGeometry scene = MakeScene(options);
  std::vector<SynthCapture> views;
  std::mt19937_64 rng(options.seed ^ 0xC2B2AE3D27D4EB4FULL);
  std::normal_distribution<double> gauss(0.0, 1.0);
  auto random_direction = [&] {
    Eigen::Vector3d d(gauss(rng), gauss(rng), gauss(rng));
    return Eigen::Vector3d(d.normalized());
  };
  for (int v = 0; v < options.views; ++v) {
    SynthOptions one = options;
    one.views = 1;
    one.seed = options.seed + 1000003ULL * static_cast<std::uint64_t>(v);
    one.camera.azimuth_deg = options.camera.azimuth_deg + 360.0 * v / options.views;
    SynthCapture capture = Synthesize(one, scene);
    if (v > 0 && (options.extrinsic_error_mm > 0.0 || options.extrinsic_error_deg > 0.0)) {
      Eigen::Isometry3d recorded = capture.T_base_camera;
      recorded.linear() =
          Eigen::AngleAxisd(options.extrinsic_error_deg * kDeg, random_direction()).toRotationMatrix() *
          capture.T_base_camera.linear();
      recorded.translation() += 1e-3 * options.extrinsic_error_mm * random_direction();
      capture.recorded_T_base_camera = recorded;
    }
    views.push_back(std::move(capture));
  }
  return views;
}

void WriteViews(const std::filesystem::path& folder, const std::vector<SynthCapture>& views, bool overwrite) {
  if (views.empty()) throw InputError(fmt::format("{}: no view to write", folder.string()));
  PrepareFolder(folder, overwrite);
  nlohmann::json scene_json = views.front().scene_json;
  nlohmann::json list = nlohmann::json::array();
  for (std::size_t v = 0; v < views.size(); ++v) {
    const SynthCapture& view = views[v];
    const std::string name = fmt::format("view{}", v);
    PrepareFolder(folder / "views" / name, overwrite);
    WriteViewFiles(folder / "views" / name, view);
    const Eigen::Isometry3d recorded = view.recorded_T_base_camera.value_or(view.T_base_camera);
    const Eigen::Isometry3d error = recorded * view.T_base_camera.inverse();
    std::vector<double> truth_pose;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) truth_pose.push_back(view.T_base_camera.matrix()(r, c));
    }
    list.push_back({{"name", name},
                    {"azimuth_deg", view.scene_json.at("camera_placement").at("azimuth_deg")},
                    {"T_base_camera_true", truth_pose},
                    {"recorded_centre_error_m", (recorded.translation() - view.T_base_camera.translation()).norm()},
                    {"recorded_rotation_error_deg", Eigen::AngleAxisd(error.linear()).angle() / kDeg}});
  }
  scene_json["views"] = list;
  WriteMeshPly(folder / "truth.ply", views.front().scene.workpiece);
  WriteContactsCsv(folder / "contacts.csv", views.front().contacts);
  WriteFileAtomically(folder / "scene.json", [&](std::ostream& out) { out << scene_json.dump(2) << '\n'; });
}

std::vector<Eigen::Vector3d> VisibleWorkpiecePoints(const SynthCapture& capture, int stride, int margin_px) {
  std::vector<Eigen::Vector3d> points;
  const int w = capture.camera.width;
  const int h = capture.camera.height;
  auto workpiece = [&](int u, int v) {
    return u >= 0 && v >= 0 && u < w && v < h && capture.label[static_cast<std::size_t>(v) * w + u] == kLabelWorkpiece;
  };
  for (int v = 0; v < h; v += stride) {
    for (int u = 0; u < w; u += stride) {
      const float z = capture.ideal_z[static_cast<std::size_t>(v) * w + u];
      if (!workpiece(u, v) || !std::isfinite(z)) continue;
      bool interior = true;
      for (int dv = -margin_px; dv <= margin_px && interior; dv += std::max(1, margin_px)) {
        for (int du = -margin_px; du <= margin_px && interior; du += std::max(1, margin_px)) {
          interior = workpiece(u + du, v + dv);
        }
      }
      if (interior) points.push_back(capture.T_base_camera * (PixelRay(capture.camera, u, v) * static_cast<double>(z)));
    }
  }
  return points;
}

}  // namespace glide::synth
