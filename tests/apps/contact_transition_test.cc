// The contact transition end to end: glide's own plan (perceived, fitted, landed within the
// field's error band) in closed loop with the integral adaptive admittance on the TRUE mesh,
// on the bundled mirror and on workpieces nothing was tuned on (an analytic sphere cap, a
// lying cylinder and a torus top rendered with glide synth, seeds 641-643, and the scanned
// part, seed 624). Each shape is fitted once; the closed loop then runs under every
// condition the controller must hold with unchanged gains: the environment's stiffness from
// a soft pad to a stiff housing, the surface 3 mm off the field on either side, a sensor
// bias, friction, and a four times shorter period.

#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/pipeline/closed_loop.h"
#include "apps/pipeline/run.h"
#include "apps/report/field_report.h"
#include "apps/synth/synth.h"
#include "control/contact_surface.h"
#include "control/force_metrics.h"
#include "io/formats.h"
#include "surface/field_model.h"
#include "surface/mesh_scene.h"
#include "tests/support/analytic_shapes.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;

// The true surface moved `offset` along its normal (> 0: toward the tool, the field 3 mm
// inside the part; < 0: the field 3 mm above it).
class OffsetSurface final : public control::ContactSurface {
 public:
  OffsetSurface(const control::ContactSurface& base, double offset) : base_(&base), offset_(offset) {}
  [[nodiscard]] control::SurfaceQuery Query(const Eigen::Vector3d& p) const noexcept override {
    control::SurfaceQuery q = base_->Query(p);
    q.signed_distance -= offset_;
    return q;
  }

 private:
  const control::ContactSurface* base_;
  double offset_;
};

struct Prepared {
  std::string name;
  test::TempDir dir;
  std::optional<FieldModel> model;
  std::optional<MeshScene> truth;
  Eigen::Vector3d from, to;
  double heldout_rms_m = 0.0;
};

Eigen::Vector3d Vec(const nlohmann::json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }

// Runs `glide run` on the capture once (perceive, fit, choose x0 and x*, plan, gate) and
// keeps its field, its points and the truth.
void Prepare(Prepared& p, const fs::path& capture) {
  const RunResult result = RunEndToEnd(capture, p.dir / "run");
  ASSERT_TRUE(fs::exists(p.dir / "run" / "field.model")) << p.name << ": " << result.error;
  const nlohmann::json run = nlohmann::json::parse(test::ReadText(p.dir / "run" / "run.json"));
  ASSERT_TRUE(run.contains("points")) << run.dump(2);
  p.from = Vec(run["points"]["from_m"]);
  p.to = Vec(run["points"]["to_m"]);
  p.model.emplace(ReadFieldModel(p.dir / "run" / "field.model"));
  p.heldout_rms_m = report::FieldErrorFromMetadata(p.model->metadata).heldout_rms_raw_m;
  p.truth.emplace(ReadMeshPly(capture / "truth.ply"), "truth");
}

void PrepareSynthetic(Prepared& p, const TriangleMesh& mesh, std::uint64_t seed) {
  WriteMeshPly(p.dir / (p.name + ".ply"), mesh);
  synth::SynthOptions options;
  options.scene = "mesh";
  options.mesh_path = p.dir / (p.name + ".ply");
  options.seed = seed;
  synth::WriteCapture(p.dir / "capture", synth::Synthesize(options), false);
  Prepare(p, p.dir / "capture");
}

struct Case {
  std::string label = "nominal";
  double stiffness = 5000.0;  // true k_e [N/m]
  double period = 0.008;      // [s]
  double offset = 0.0;        // of the true surface from the field's [m]
  double bias = 0.0;          // of the sensor along tool z [N]
  double friction = 0.0;
  double noise = 0.3;  // [N]
  double damping_ratio = control::ContactOptions{}.damping_ratio;
  bool check_stability = true;  // false: run gains the start-up check would refuse
};

struct Outcome {
  control::ForceMetrics metrics;
  bool retracted = false;
  bool reached = false;
  double tare = 0.0;  // the bias the controller measured [N]
  int crossings = 0;  // sign changes of the force error (0.05 N hysteresis) during the hold
};

Outcome RunCase(const Prepared& p, const Case& c) {
  control::ControllerOptions controller;
  controller.period = c.period;
  controller.contact.damping_ratio = c.damping_ratio;
  controller.enforce_stability_bound = c.check_stability;
  control::SimulationOptions simulation;
  simulation.environment.stiffness = c.stiffness;
  simulation.environment.friction = c.friction;
  simulation.sensor.noise_std = c.noise;
  simulation.sensor.bias(2) = c.bias;
  controller.plant = control::PlantOf(simulation);
  const control::MeshContactSurface mesh(*p.truth);
  const OffsetSurface surface(mesh, c.offset);
  control::ContactSimulation sim(surface, controller, simulation);
  const LmdsOptions lmds = WithLanding(RunLmdsDefaults(), controller, 10.0, p.heldout_rms_m);
  const ClosedLoopResult loop = RunClosedLoop(p.model->field, p.to, lmds, sim, p.from);
  Outcome out;
  out.metrics = control::ComputeForceMetrics(loop.ticks);
  out.retracted = loop.retracted;
  out.reached = loop.reached;
  out.tare = sim.controller().tare()(2);
  // The hold is the last HoldTicks of the log: a static press, nothing but the loop itself
  // to make the force change sign once the slide's last disturbance has decayed.
  int sign = 0;
  const std::size_t hold = control::HoldTicks(control::kDefaultHoldS, c.period);
  for (std::size_t i = loop.ticks.size() > hold ? loop.ticks.size() - hold : 0; i < loop.ticks.size(); ++i) {
    const control::SimulationTick& tick = loop.ticks[i];
    const double error = tick.f_true - tick.f_desired;
    const int now = error > 0.05 ? 1 : error < -0.05 ? -1 : sign;
    if (sign != 0 && now != sign) ++out.crossings;
    sign = now;
  }
  const control::ForceMetrics& m = out.metrics;
  std::printf("[transition] %-14s %-22s contact %.3f s  overshoot %.3f N  rms %.3f N  max %.3f N  crossings %d%s\n",
              p.name.c_str(), c.label.c_str(), m.contact_time_s, m.contact_overshoot_N, m.force_rms_error_N,
              m.force_max_abs_error_N, out.crossings, out.retracted ? "  RETRACTED" : "");
  return out;
}

// Contact without impact, as every shape must make it.
void ExpectContactWithoutImpact(const Prepared& p) {
  // The nominal run: T = 8 ms, 10 N, 0.3 N noise, k_e = 5000 N/m, 2 s hold.
  const Outcome nominal = RunCase(p, {});
  ASSERT_TRUE(nominal.metrics.HasSteadyState()) << p.name;
  EXPECT_TRUE(nominal.reached) << p.name;
  EXPECT_FALSE(nominal.retracted) << p.name;
  EXPECT_LE(nominal.metrics.contact_overshoot_N, 1.0) << p.name;
  EXPECT_LE(nominal.metrics.force_rms_error_N, 0.3) << p.name;
  EXPECT_LE(nominal.metrics.force_max_abs_error_N, 1.0) << p.name;

  // The same gains from a soft pad to a stiff housing: in the band, no retract, and no
  // oscillation (noise-free, the error changes sign at most a few times during the hold).
  for (double stiffness : {1000.0, 5000.0, 20000.0, 50000.0}) {
    Case c;
    c.stiffness = stiffness;
    c.label = "k_e " + std::to_string(static_cast<int>(stiffness));
    const Outcome o = RunCase(p, c);
    ASSERT_TRUE(o.metrics.HasSteadyState()) << p.name << " " << c.label;
    EXPECT_FALSE(o.retracted) << p.name << " " << c.label;
    EXPECT_LE(o.metrics.force_max_abs_error_N, 1.5) << p.name << " " << c.label;
    c.noise = 0.0;
    c.label += " quiet";
    const Outcome quiet = RunCase(p, c);
    EXPECT_LE(quiet.crossings, 3) << p.name << " " << c.label;
  }

  // The surface 3 mm off the field either side: contact made and held in the band.
  for (double offset : {0.003, -0.003}) {
    Case c;
    c.offset = offset;
    c.label = offset > 0 ? "surface +3 mm" : "surface -3 mm";
    const Outcome o = RunCase(p, c);
    ASSERT_TRUE(o.metrics.HasSteadyState()) << p.name << " " << c.label;
    EXPECT_FALSE(o.retracted) << p.name << " " << c.label;
    EXPECT_LE(o.metrics.force_max_abs_error_N, 1.5) << p.name << " " << c.label;
  }

  // A 1 N sensor bias is tared before contact, and the nominal bounds hold; so they do with
  // friction along the surface and at T = 2 ms.
  Case biased;
  biased.bias = 1.0;
  biased.label = "bias 1 N";
  Case rubbing;
  rubbing.friction = 0.3;
  rubbing.label = "friction 0.3";
  Case fast;
  fast.period = 0.002;
  fast.label = "T 2 ms";
  for (const Case& c : {biased, rubbing, fast}) {
    const Outcome o = RunCase(p, c);
    ASSERT_TRUE(o.metrics.HasSteadyState()) << p.name << " " << c.label;
    EXPECT_FALSE(o.retracted) << p.name << " " << c.label;
    EXPECT_LE(o.metrics.contact_overshoot_N, 1.0) << p.name << " " << c.label;
    EXPECT_LE(o.metrics.force_rms_error_N, 0.3) << p.name << " " << c.label;
    EXPECT_LE(o.metrics.force_max_abs_error_N, 1.0) << p.name << " " << c.label;
    if (c.bias != 0.0) {
      EXPECT_NEAR(o.tare, c.bias, 0.15) << p.name;
    }
  }
}

TEST(SlowContactTransition, BundledMirrorMakesContactWithoutImpactAndNoLaterThanBefore) {
  Prepared p;
  p.name = "mirror";
  Prepare(p, test::SourceDir() / "datasets" / "mirror");
  if (HasFatalFailure()) return;
  ExpectContactWithoutImpact(p);
  // Before the transition, the demo's closed loop made contact at 0.448 s (a 2 mm standoff
  // and the controller's lead, 1.75 N of overshoot); landing in the error band may cost at
  // most half as long again.
  const Outcome nominal = RunCase(p, {});
  EXPECT_LE(nominal.metrics.contact_time_s, 1.5 * 0.448);
  // The oscillation check can fail: damping scheduled for zeta = 0.1 rings at the stiff end
  // (gains the start-up check refuses over the whole range, run here without it).
  Case ringing;
  ringing.stiffness = 50000.0;
  ringing.noise = 0.0;
  ringing.damping_ratio = 0.1;
  ringing.check_stability = false;
  ringing.label = "zeta 0.1 k_e 50000";
  EXPECT_GT(RunCase(p, ringing).crossings, 3);
}

TEST(SlowContactTransition, SphereCapMakesContactWithoutImpact) {
  Prepared p;
  p.name = "sphere_cap";
  PrepareSynthetic(p, test::Triangulate(test::SphereCap()), 641);
  if (HasFatalFailure()) return;
  ExpectContactWithoutImpact(p);
}

TEST(SlowContactTransition, LyingCylinderMakesContactWithoutImpact) {
  Prepared p;
  p.name = "lying_cylinder";
  PrepareSynthetic(p, test::Triangulate(test::LyingCylinder()), 642);
  if (HasFatalFailure()) return;
  ExpectContactWithoutImpact(p);
}

TEST(SlowContactTransition, TorusTopMakesContactWithoutImpact) {
  Prepared p;
  p.name = "torus_top";
  PrepareSynthetic(p, test::Triangulate(test::TorusTop()), 643);
  if (HasFatalFailure()) return;
  ExpectContactWithoutImpact(p);
}

// The scanned part: its mesh is made of flat facets about 10 mm across with kinks of 10-20
// degrees between them, which the field (fitted to 2 mm of range noise) rounds off; the
// feed the force loop can follow slows the slide so that the force stays in the band.
TEST(SlowContactTransition, ScannedPartMakesContactWithoutImpactRealData) {
  const auto real = test::RealDataDir();
  if (!real) GTEST_SKIP() << "GLIDE_REAL_DATA is not set";
  Prepared p;
  p.name = "scanned_part";
  PrepareSynthetic(p, ReadMeshPly(*real / "rosind_training_snp_part_scan.ply"), 624);
  if (HasFatalFailure()) return;
  ExpectContactWithoutImpact(p);
}

}  // namespace
}  // namespace glide
