// The planner on the bundled mirror capture (datasets/mirror) with the paper's x0 and x*:
// fields fitted by surface/'s SVR to samples of truth.ply and to the perceived depth
// frame; every claim is checked against truth.ply itself (Embree signed distance).

#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "io/capture.h"
#include "io/formats.h"
#include "perception/perception.h"
#include "planning/lmds.h"
#include "planning/penetration_gate.h"
#include "planning/trajectory.h"
#include "surface/mesh_scene.h"
#include "surface/svr_fit.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

const Eigen::Vector3d kStart(0.356, -0.100, 0.37);
const Eigen::Vector3d kTarget(0.356, 0.040, 0.315);

std::filesystem::path MirrorDir() { return test::SourceDir() / "datasets" / "mirror"; }

// truth.ply's vertices with area-weighted vertex normals.
SurfaceCloud TruthSamples(const TriangleMesh& mesh) {
  SurfaceCloud cloud;
  cloud.points = mesh.vertices;
  cloud.normals = Eigen::Matrix3Xd::Zero(3, mesh.vertices.cols());
  for (Eigen::Index t = 0; t < mesh.triangles.cols(); ++t) {
    const Eigen::Vector3i f = mesh.triangles.col(t);
    const Eigen::Vector3d n = (mesh.vertices.col(f(1)) - mesh.vertices.col(f(0)))
                                  .cross(mesh.vertices.col(f(2)) - mesh.vertices.col(f(0)));
    for (int k = 0; k < 3; ++k) cloud.normals.col(f(k)) += n;
  }
  for (Eigen::Index i = 0; i < cloud.normals.cols(); ++i) cloud.normals.col(i).normalize();
  // The face to be polished (the paper's data are contacts on it), not the housing wall:
  // with the wall's sharp corner in the data the smooth fit sits 1.2-1.6 mm below the face
  // around x* (measured, epsilon 1-2 mm), which is the field's error, not the planner's.
  const double min_nz = 0.5;
  SurfaceCloud face;
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < cloud.points.cols(); ++i) {
    if (cloud.normals(2, i) > min_nz) keep.push_back(i);
  }
  face.points.resize(3, static_cast<Eigen::Index>(keep.size()));
  face.normals.resize(3, static_cast<Eigen::Index>(keep.size()));
  for (std::size_t k = 0; k < keep.size(); ++k) {
    face.points.col(static_cast<Eigen::Index>(k)) = cloud.points.col(keep[k]);
    face.normals.col(static_cast<Eigen::Index>(k)) = cloud.normals.col(keep[k]);
  }
  face.width = static_cast<int>(keep.size());
  return face;
}

// A fixed fit (no search) that takes well under 3 s: sigma 5 cm, C 10, offsets +/-1 cm, one
// piece. epsilon 0.7 mm for the noise-free truth samples, 2 mm for the perceived frame. One
// piece: split into the face and the housing wall with these fixed parameters, the face
// piece's zero set lies 1.0-1.2 mm under the truth around x* (measured 1.17 mm deepest, against
// 0.92 mm for one piece): a 2 mm tube and C 10 hold it no closer. auto's pieced field is run
// below.
FitOptions QuickFit(double epsilon) {
  FitOptions o;
  o.sigma = 0.05;
  o.C = 10.0;
  o.epsilon = epsilon;
  o.offsets = {0.01};
  o.max_points = 600;
  o.split_pieces = false;
  return o;
}

struct RunStats {
  double deepest = 0.0;             // min over samples of d_truth - tool_radius [m]
  double worst_after_contact = 0.0; // max |d_truth - tool_radius| from first contact on [m]
  double target_error = 0.0;        // |x_last - projected x*| [m]
  double target_off_truth = 0.0;    // d_truth(projected x*) - tool_radius [m]
  double contact_t = -1.0;
  double contact_y = 0.0;
};

RunStats Measure(const MeshScene& truth, const PlannedTrajectory& traj, double tool_radius) {
  RunStats s;
  s.target_error = traj.final_error_m;
  s.target_off_truth = truth.SignedDistance(traj.target) - tool_radius;
  for (std::size_t i = 0; i < traj.samples.size(); ++i) {
    const double d = truth.SignedDistance(traj.samples[i].x) - tool_radius;
    s.deepest = std::min(s.deepest, d);
    if (traj.first_contact >= 0 && static_cast<int>(i) >= traj.first_contact) {
      s.worst_after_contact = std::max(s.worst_after_contact, std::abs(d));
    }
  }
  if (traj.first_contact >= 0) {
    s.contact_t = traj.samples[static_cast<std::size_t>(traj.first_contact)].t;
    s.contact_y = traj.samples[static_cast<std::size_t>(traj.first_contact)].x.y();
  }
  return s;
}

void ExpectPaperRun(const DistanceField& field, const MeshScene& truth, double tool_radius, const char* label) {
  LmdsOptions options;
  options.tool_radius = tool_radius;
  const Lmds lmds(field, kTarget, options);
  const PlannedTrajectory traj = IntegrateTrajectory(lmds, kStart);
  ASSERT_TRUE(traj.reached) << label << ": " << StopReasonName(traj.stop) << " after " << traj.steps << " steps";
  ASSERT_GE(traj.first_contact, 0) << label;
  const RunStats s = Measure(truth, traj, tool_radius);
  EXPECT_LE(s.target_error, 1e-3) << label;          // stops within 1 mm of the projected x*
  EXPECT_GT(s.deepest, -1e-3) << label;              // never more than 1 mm into truth.ply
  EXPECT_LT(s.worst_after_contact, 1.5e-3) << label; // within 1.5 mm of it from contact on
  // It approaches first (contact well after the start, well before the target in y) and
  // then slides: at least the last 3 cm in y (about 5 cm, measured) are in contact.
  EXPECT_GT(s.contact_t, 0.1) << label;
  EXPECT_LT(s.contact_y, kTarget.y() - 0.03) << label;
  GateOptions gate_options;
  gate_options.tool_radius = tool_radius;
  const GateReport gate = CheckPenetration(truth, traj.samples, gate_options);
  EXPECT_TRUE(gate.penetration_free) << label << ": " << gate.Describe();
  std::printf("[ measured ] mirror %s, r_tool %.1f mm: %d steps (%.3f s), path %.4f m, contact at %.3f s (y %.4f), "
              "final error %.3f mm, projected x* %.3f mm off truth, deepest into truth %.3f mm, max |d| after "
              "contact %.3f mm, gate min clearance %.3f mm\n",
              label, tool_radius * 1e3, traj.steps, traj.duration_s, traj.path_length_m, s.contact_t, s.contact_y,
              s.target_error * 1e3, s.target_off_truth * 1e3, -s.deepest * 1e3, s.worst_after_contact * 1e3,
              gate.min_clearance_m * 1e3);
}

class Mirror : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    mesh_ = std::make_unique<TriangleMesh>(ReadMeshPly(MirrorDir() / "truth.ply"));
    truth_ = std::make_unique<MeshScene>(*mesh_, "truth.ply");
  }
  static void TearDownTestSuite() {
    truth_.reset();
    mesh_.reset();
  }
  static std::unique_ptr<TriangleMesh> mesh_;
  static std::unique_ptr<MeshScene> truth_;
};
std::unique_ptr<TriangleMesh> Mirror::mesh_;
std::unique_ptr<MeshScene> Mirror::truth_;

TEST_F(Mirror, PaperRunOnAFieldFittedToTruthSamples) {
  const FieldFit fit = FitDistanceField(TruthSamples(*mesh_), QuickFit(0.0007), "truth.ply samples");
  std::printf("[ measured ] mirror truth-sample fit: %ld SV in %.2f s, validation RMS %.3f mm\n",
              static_cast<long>(fit.field.size()), fit.stats.fit_time_s, fit.stats.validation.rms_m * 1e3);
  ExpectPaperRun(fit.field, *truth_, 0.0, "truth-sample field");
  ExpectPaperRun(fit.field, *truth_, 0.005, "truth-sample field");
}

TEST_F(Mirror, PaperRunOnAFieldFittedToThePerceivedDepthFrame) {
  const PerceptionResult perceived = PerceiveCapture(ReadCapture(MirrorDir()), PerceptionOptions{});
  const FieldFit fit = FitDistanceField(perceived.cloud, QuickFit(0.002), "perceived mirror");
  std::printf("[ measured ] mirror perceived fit: %ld points, %ld SV in %.2f s, validation RMS %.3f mm\n",
              static_cast<long>(perceived.cloud.size()), static_cast<long>(fit.field.size()), fit.stats.fit_time_s,
              fit.stats.validation.rms_m * 1e3);
  ExpectPaperRun(fit.field, *truth_, 0.0, "perceived field");
}

// What `glide run` fits: auto, defaults (its search, the fine level and the split into the
// face and the housing wall).
TEST_F(Mirror, PaperRunOnAnAutoFieldFittedToThePerceivedDepthFrame) {
  const PerceptionResult perceived = PerceiveCapture(ReadCapture(MirrorDir()), PerceptionOptions{});
  const FieldFit fit = FitDistanceField(perceived.cloud, FitOptions{}, "perceived mirror");
  std::printf("[ measured ] mirror perceived auto fit: %zu piece(s) (split: %s), %ld SV, %.2f s in all, validation "
              "RMS %.3f mm\n",
              fit.field.piece_count(), ToString(fit.stats.split_outcome), static_cast<long>(fit.field.size()),
              fit.stats.total_time_s, fit.stats.validation.rms_m * 1e3);
  ExpectPaperRun(fit.field, *truth_, 0.0, "perceived auto field");
  ExpectPaperRun(fit.field, *truth_, 0.005, "perceived auto field");
}

}  // namespace
}  // namespace glide
