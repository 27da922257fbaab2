// Accuracy of the fitted distance field on `glide synth` captures the fit was never tuned
// on: the field is fitted with --preset auto (and paper, reported beside) to
// (a) the depth frame through perception and (b) the taught contacts, and compared with
// the truth mesh's signed distance over points within 1 cm of the part of the truth the
// data saw. Seeds were picked before the tests first ran and never changed.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "apps/synth/synth.h"
#include "perception/perception.h"
#include "surface/mesh_scene.h"
#include "surface/svr_fit.h"

namespace glide {
namespace {

enum class Source { kDepth, kContacts };

struct SynthFieldCase {
  std::string scene;
  std::uint64_t seed;
  Source source;
};

std::string CaseName(const SynthFieldCase& c) {
  return c.scene + (c.source == Source::kDepth ? "_depth" : "_contacts") + "_seed" + std::to_string(c.seed);
}

// Probes x = q + t n (q on the truth, n its normal, t uniform in [-1, 1] cm) with the truth
// mesh's signed distance at x, its gradient there and the normal n at q.
//
// The field's normal is compared with the gradient of the truth's signed distance at x: the
// normal of the truth point nearest x, which is what grad Gamma / |grad Gamma| should be. That
// is n(q) except for probes inside the body near a convex crease (t < 0 within |t| of a wall),
// whose nearest truth point is on the wall: there an exact distance field's normal is the
// wall's, 90 deg from n(q). Against n(q) such probes were a floor for any field (2-3 % of the
// probes on the depth frames); the figures against n(q) are printed beside.
struct Probes {
  std::vector<Eigen::Vector3d> x, normal, gradient;
  std::vector<double> distance;
  std::vector<bool> face_interior;  // base point on the face, at least kRimMargin from every wall
};

// The workpieces are a face on a block or shell whose sides (walls, steeper than 60 deg) meet
// the face in a sharp crease. A smooth field rounds that crease off over about a kernel width
// (docs/method.md, "Multi-scale field"), so normals are also reported over the face at least
// this far from the walls, where a crease does not reach.
constexpr double kRimMargin = 0.03;  // [m]

TriangleMesh Walls(const TriangleMesh& mesh) {
  TriangleMesh walls;
  walls.vertices = mesh.vertices;
  walls.triangles.resize(3, mesh.triangles.cols());
  Eigen::Index k = 0;
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.triangles(0, f));
    const Eigen::Vector3d n =
        (mesh.vertices.col(mesh.triangles(1, f)) - a).cross(mesh.vertices.col(mesh.triangles(2, f)) - a).normalized();
    if (std::abs(n.z()) < 0.5) walls.triangles.col(k++) = mesh.triangles.col(f);
  }
  walls.triangles.conservativeResize(3, k);
  return walls;
}

// Convex hull of the points' (x, y), counter-clockwise (Andrew's monotone chain).
std::vector<Eigen::Vector2d> ConvexHull(const std::vector<Eigen::Vector3d>& points) {
  std::vector<Eigen::Vector2d> p;
  p.reserve(points.size());
  for (const Eigen::Vector3d& q : points) p.push_back(q.head<2>());
  std::sort(p.begin(), p.end(), [](const auto& a, const auto& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
  auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
  };
  std::vector<Eigen::Vector2d> hull(2 * p.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], p[i]) <= 0) --k;
    hull[k++] = p[i];
  }
  for (std::size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(hull[k - 2], hull[k - 1], p[i - 1]) <= 0) --k;
    hull[k++] = p[i - 1];
  }
  hull.resize(k > 1 ? k - 1 : k);
  return hull;
}

bool InsideHull(const std::vector<Eigen::Vector2d>& hull, const Eigen::Vector2d& q) {
  for (std::size_t i = 0; i < hull.size(); ++i) {
    const Eigen::Vector2d a = hull[i];
    const Eigen::Vector2d b = hull[(i + 1) % hull.size()];
    if ((b - a).x() * (q - a).y() - (b - a).y() * (q - a).x() < 0.0) return false;
  }
  return true;
}

// Surface points the data saw. Depth: synth::VisibleWorkpiecePoints (the face's interior as
// the camera saw it, walls included where it saw them) moved onto the truth. Contacts: the truth
// points under the in-contact tool centres, each spread over a disc of half the stroke
// spacing (the region between strokes the contacts cover) and projected onto the truth.
std::vector<Eigen::Vector3d> SeenSurface(const synth::SynthCapture& s, const synth::SynthOptions& so, Source source,
                                         const MeshScene& truth, std::mt19937& rng) {
  std::vector<Eigen::Vector3d> seen;
  if (source == Source::kDepth) {
    for (const Eigen::Vector3d& p : synth::VisibleWorkpiecePoints(s)) {
      const ClosestPoint c = truth.Closest(p, 0.01);
      if (c.found) seen.push_back(c.point);
    }
    return seen;
  }
  std::vector<Eigen::Vector3d> touched, touched_normal;
  for (std::size_t i = 0; i < s.contacts.size(); ++i) {
    if (!s.in_contact[i]) continue;
    const ClosestPoint c = truth.Closest(s.contacts[i].p_base_tool, 0.05);
    if (!c.found) continue;
    touched.push_back(c.point);
    touched_normal.push_back(c.normal);
  }
  if (touched.empty()) return seen;
  // The taught region: the convex hull of the contacts seen from above (the strokes run over
  // the face, whose normals are within max_slope_deg of +z); discs around the outermost
  // contacts reach past it, and that is ground the contacts never covered.
  const std::vector<Eigen::Vector2d> hull = ConvexHull(touched);
  const double radius = 0.5 * so.contacts.stroke_spacing_m;
  std::uniform_int_distribution<std::size_t> pick(0, touched.size() - 1);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < 6000; ++i) {
    const std::size_t j = pick(rng);
    const Eigen::Vector3d t1 = touched_normal[j].unitOrthogonal();
    const Eigen::Vector3d t2 = touched_normal[j].cross(t1);
    const double a = 2.0 * std::numbers::pi * unit(rng);
    const double r = radius * std::sqrt(unit(rng));
    const ClosestPoint c = truth.Closest(touched[j] + r * (std::cos(a) * t1 + std::sin(a) * t2), 0.02);
    if (c.found && InsideHull(hull, c.point.head<2>())) seen.push_back(c.point);
  }
  return seen;
}

Probes ProbeSeenSurface(const std::vector<Eigen::Vector3d>& seen, const MeshScene& truth, const MeshScene& walls,
                        int count, std::mt19937& rng) {
  Probes p;
  std::uniform_int_distribution<std::size_t> pick(0, seen.size() - 1);
  std::uniform_real_distribution<double> offset(-0.01, 0.01);
  for (int i = 0; i < count; ++i) {
    const ClosestPoint c = truth.Closest(seen[pick(rng)], 0.001);
    if (!c.found) continue;
    const double t = offset(rng);
    const Eigen::Vector3d x = c.point + t * c.normal;
    p.x.push_back(x);
    p.normal.push_back(c.normal);
    p.distance.push_back(truth.SignedDistance(x, 0.05));
    // The gradient: along x minus its nearest truth point, signed by the pseudo-normal; on the
    // surface itself (within 1 um) the pseudo-normal.
    const ClosestPoint nearest = truth.Closest(x, 0.05);
    Eigen::Vector3d gradient = nearest.pseudo_normal;
    if (nearest.distance > 1e-6) {
      gradient = (x - nearest.point).normalized();
      if (gradient.dot(nearest.pseudo_normal) < 0.0) gradient = -gradient;
    }
    p.gradient.push_back(gradient);
    p.face_interior.push_back(c.normal.z() >= 0.5 && !walls.Closest(c.point, kRimMargin).found);
  }
  return p;
}

struct Accuracy {
  double rms_m = 0.0;
  double trusted = 0.0;
  double normal_p95_deg = 0.0;       // against the truth's signed-distance gradient at x
  double base_normal_p95_deg = 0.0;  // against n(q), the probe's base normal (see Probes)
};

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.dot(b), -1.0, 1.0)) * 180.0 / std::numbers::pi;
}

double P95(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(0.95 * (static_cast<double>(v.size()) - 1.0))];
}

Accuracy Measure(const DistanceField& field, const Probes& probes, bool face_interior_only = false) {
  Accuracy a;
  double sum2 = 0.0;
  std::size_t ok = 0;
  std::size_t n_used = 0;
  std::vector<double> angles, base_angles;
  for (std::size_t i = 0; i < probes.x.size(); ++i) {
    if (face_interior_only && !probes.face_interior[i]) continue;
    ++n_used;
    const FieldSample s = field.Evaluate(probes.x[i]);
    sum2 += (s.gamma - probes.distance[i]) * (s.gamma - probes.distance[i]);
    if (s.status == FieldStatus::kOk) ++ok;
    angles.push_back(AngleDeg(s.normal, probes.gradient[i]));
    base_angles.push_back(AngleDeg(s.normal, probes.normal[i]));
  }
  if (n_used == 0) return a;
  const auto n = static_cast<double>(n_used);
  a.rms_m = std::sqrt(sum2 / n);
  a.trusted = static_cast<double>(ok) / n;
  a.normal_p95_deg = P95(angles);
  a.base_normal_p95_deg = P95(base_angles);
  return a;
}

void Print(const std::string& name, const char* preset, const FieldFit& fit, const Accuracy& a, const Accuracy& face) {
  std::string levels;
  for (const FieldLevel& level : fit.field.levels()) {
    levels += (levels.empty() ? "" : " + ") + std::to_string(level.coefficients.size()) + " SV at sigma " +
              std::to_string(level.sigma).substr(0, 6);
  }
  std::printf("[ %s ] %s: sigma %.3f C %.3g eps %.4f | %s, %zu piece(s) (split: %s), fit %.2f s (total %.2f s, %zu "
              "cand.) | RMS %.3f mm, trusted %.1f %%, normal p95 %.2f deg (against n(q): %.2f) | face >= 3 cm from "
              "walls: RMS %.3f mm, normal p95 %.2f deg\n",
              name.c_str(), preset, fit.params.sigma, fit.params.C, fit.params.epsilon, levels.c_str(),
              fit.field.piece_count(), ToString(fit.stats.split_outcome), fit.stats.fit_time_s, fit.stats.total_time_s,
              fit.stats.candidates.size(), a.rms_m * 1e3, a.trusted * 100.0, a.normal_p95_deg, a.base_normal_p95_deg,
              face.rms_m * 1e3, face.normal_p95_deg);
}

struct CaseResult {
  FieldFit fit, paper;
  Accuracy seen, face, paper_seen, paper_face;
};

CaseResult RunCase(const SynthFieldCase& tc) {
  synth::SynthOptions so;
  so.scene = tc.scene;
  so.seed = tc.seed;
  const synth::SynthCapture s = synth::Synthesize(so);

  PerceptionOptions po;
  SurfaceCloud cloud;
  if (tc.source == Source::kDepth) {
    Capture capture;
    capture.frames = s.frames;
    capture.camera = s.camera;
    capture.T_base_camera = s.T_base_camera;
    cloud = PerceiveCapture(capture, po).cloud;
  } else {
    po.tool_radius = so.contacts.tool_radius_m;  // the ball tool the contacts were taught with
    cloud = PerceiveContacts(s.contacts, po).cloud;
  }
  EXPECT_GT(cloud.size(), 200);

  const MeshScene truth(s.scene.workpiece);
  const MeshScene walls(Walls(s.scene.workpiece), "walls");
  std::mt19937 rng(static_cast<unsigned>(tc.seed) * 7919u + 1u);
  const std::vector<Eigen::Vector3d> seen = SeenSurface(s, so, tc.source, truth, rng);
  EXPECT_GT(seen.size(), 100u);
  const Probes probes = ProbeSeenSurface(seen, truth, walls, 2000, rng);
  EXPECT_GT(probes.x.size(), 1900u);

  CaseResult r;
  FitOptions options;  // --preset auto, defaults
  r.fit = FitDistanceField(cloud, options, CaseName(tc));
  r.seen = Measure(r.fit.field, probes);
  r.face = Measure(r.fit.field, probes, true);
  FitOptions paper_options;
  paper_options.preset = FieldPreset::kPaper;
  r.paper = FitDistanceField(cloud, paper_options, CaseName(tc));
  r.paper_seen = Measure(r.paper.field, probes);
  r.paper_face = Measure(r.paper.field, probes, true);
  Print(CaseName(tc), "auto", r.fit, r.seen, r.face);
  Print(CaseName(tc), "paper", r.paper, r.paper_seen, r.paper_face);
  return r;
}

class FieldSynthAccuracySlow : public ::testing::TestWithParam<SynthFieldCase> {};

// The field's targets over the surface the data saw: RMS <= 1 mm, >= 99 % trusted, normal p95
// <= 5 deg, from the depth frame (through perception, walls the camera saw included) and from
// the taught contacts. From the depth frames auto's field is pieced (the face and each seen
// wall side, docs/method.md "Pieced field"); the face at least 3 cm from the walls is held to
// the same 5 deg on its own.
// One smooth piece cannot meet the whole-surface normal target from the depth frames: it
// rounds the creases (docs/method.md, "Pieced field", for the figures).
TEST_P(FieldSynthAccuracySlow, AutoPresetMeetsTheAccuracyTargetsPaperPresetReportedBeside) {
  const SynthFieldCase& tc = GetParam();
  const CaseResult r = RunCase(tc);
  EXPECT_LE(r.seen.rms_m, 0.001) << CaseName(tc);
  EXPECT_GE(r.seen.trusted, 0.99) << CaseName(tc);
  EXPECT_LE(r.seen.normal_p95_deg, 5.0) << CaseName(tc);
  if (tc.source == Source::kDepth) {
    EXPECT_LE(r.face.normal_p95_deg, 5.0) << CaseName(tc) << " (face >= 3 cm from the walls)";
    EXPECT_STREQ(ToString(r.fit.stats.split_outcome), "kept") << CaseName(tc) << ": every scene shows a wall side";
  }
  // The paper's 1 cm tube is far coarser.
  EXPECT_GT(r.paper_seen.rms_m, r.seen.rms_m) << CaseName(tc);
}

INSTANTIATE_TEST_SUITE_P(Scenes, FieldSynthAccuracySlow,
                         ::testing::Values(SynthFieldCase{"mirror", 41, Source::kDepth},
                                           SynthFieldCase{"mirror", 41, Source::kContacts},
                                           SynthFieldCase{"wave", 42, Source::kDepth},
                                           SynthFieldCase{"wave", 42, Source::kContacts},
                                           SynthFieldCase{"plane", 43, Source::kDepth},
                                           SynthFieldCase{"plane", 43, Source::kContacts}),
                         [](const auto& param_info) { return CaseName(param_info.param); });

}  // namespace
}  // namespace glide
