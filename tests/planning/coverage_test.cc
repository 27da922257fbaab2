// Region sampling, coverage paths and the moving-attractor program on analytic fields, checked
// against the analytic surfaces: geodesic discs, coverage of the true region, passes that stay
// on the surface, clipping at the trusted region's edge.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "io/error.h"
#include "planning/coverage.h"
#include "planning/program.h"
#include "tests/planning/analytic_fields.h"

namespace glide {
namespace {

using test::Box;
using test::CylinderField;
using test::PlaneField;
using test::SphereField;
using test::TorusField;

// Points of a true region with their area weights.
struct TrueRegion {
  std::vector<Eigen::Vector3d> points;
  std::vector<double> weights;
};

// The weighted share of the true region within `w` of a path vertex.
double CoveredFraction(const TrueRegion& region, const std::vector<Eigen::Vector3d>& path, double w) {
  double covered = 0.0, total = 0.0;
  for (std::size_t i = 0; i < region.points.size(); ++i) {
    total += region.weights[i];
    for (const Eigen::Vector3d& x : path) {
      if ((x - region.points[i]).squaredNorm() <= w * w) {
        covered += region.weights[i];
        break;
      }
    }
  }
  return covered / total;
}

// The cap of a sphere (centre c, radius r) within geodesic R of its top, on a (polar, azimuth) grid.
TrueRegion SphereCap(const Eigen::Vector3d& c, double r, double big_r) {
  TrueRegion out;
  const double max_polar = big_r / r;
  const int rings = 200, sectors = 400;
  for (int i = 0; i < rings; ++i) {
    const double polar = (i + 0.5) * max_polar / rings;
    for (int j = 0; j < sectors; ++j) {
      const double az = 2.0 * std::numbers::pi * (j + 0.5) / sectors;
      out.points.push_back(c + r * Eigen::Vector3d(std::sin(polar) * std::cos(az), std::sin(polar) * std::sin(az),
                                                   std::cos(polar)));
      out.weights.push_back(std::sin(polar));
    }
  }
  return out;
}

RegionSpec Disc(double radius) {
  RegionSpec spec;
  spec.radius = radius;
  spec.text = "disc";
  return spec;
}

std::vector<Eigen::Vector3d> OnPhases(const PlannedTrajectory& traj) {
  std::vector<Eigen::Vector3d> out;
  for (const auto& s : traj.samples) {
    if (s.phase == TrajectoryPhase::kContact || s.phase == TrajectoryPhase::kTurn) out.push_back(s.x);
  }
  return out;
}

TEST(RegionSampling, DiscOnASphereIsTheGeodesicCap) {
  const SphereField sphere{{0.0, 0.0, 0.0}, 0.06, std::nullopt};
  const RegionSpec spec = Disc(0.03);
  const CoverageOptions options;
  const SurfaceRegion region = SampleRegion(FieldQueryOf(sphere), {0.0, 0.0, 0.07}, spec, options);
  EXPECT_NEAR((region.seed() - Eigen::Vector3d(0, 0, 0.06)).norm(), 0.0, 1e-6);
  EXPECT_EQ(region.clipped_fraction(), 0.0);
  double worst_geodesic_error = 0.0, largest = 0.0;
  for (Eigen::Index i = 0; i < region.points().cols(); ++i) {
    const Eigen::Vector3d p = region.points().col(i);
    EXPECT_NEAR(p.norm(), 0.06, 2e-5);
    const double truth = 0.06 * std::acos(std::clamp(p.z() / p.norm(), -1.0, 1.0));
    worst_geodesic_error = std::max(worst_geodesic_error, region.geodesic()[static_cast<std::size_t>(i)] / truth - 1.0);
    if (region.inside()[static_cast<std::size_t>(i)]) largest = std::max(largest, truth);
  }
  // Graph geodesics never run short and at most a few per cent long.
  EXPECT_LT(worst_geodesic_error, 0.04);
  EXPECT_LE(largest, 0.03 + 1e-9);
  EXPECT_GT(largest, 0.03 - 2.0 * options.sample_spacing);
  // Contains agrees with the analytic cap away from its rim.
  EXPECT_TRUE(region.Contains(0.06 * Eigen::Vector3d(std::sin(0.4), 0.0, std::cos(0.4))));
  EXPECT_FALSE(region.Contains(0.06 * Eigen::Vector3d(std::sin(0.56), 0.0, std::cos(0.56))));
}

TEST(RegionSampling, FaceStopsAtTheFaceAngle) {
  const SphereField sphere{{0.0, 0.0, 0.0}, 0.06, std::nullopt};
  RegionSpec spec;
  spec.kind = RegionKind::kFace;
  spec.face_angle_deg = 30.0;
  spec.text = "face";
  const SurfaceRegion region = SampleRegion(FieldQueryOf(sphere), {0.0, 0.0, 0.06}, spec, CoverageOptions{});
  EXPECT_NEAR(region.max_geodesic(), 0.06 * std::numbers::pi / 6.0, 0.003);
}

TEST(RegionSampling, ClippedFractionIsTheShareOutsideTheTrustedRegion) {
  // A plane trusted only for y <= 0.01: a disc of 3 cm around the origin loses the segment beyond the chord.
  const PlaneField plane{{0, 0, 0}, {0, 0, 1}, Box{{-1, -1, -1}, {1, 0.01, 1}}};
  const RegionSpec spec = Disc(0.03);
  const SurfaceRegion region = SampleRegion(FieldQueryOf(plane), {0, 0, 0}, spec, CoverageOptions{});
  const double r = 0.03, d = 0.01;
  const double segment = r * r * std::acos(d / r) - d * std::sqrt(r * r - d * d);
  EXPECT_NEAR(region.clipped_fraction(), segment / (std::numbers::pi * r * r), 0.03);
  for (Eigen::Index i = 0; i < region.points().cols(); ++i) {
    if (region.inside()[static_cast<std::size_t>(i)]) {
      EXPECT_LE(region.points()(1, i), 0.01);
    }
  }
}

TEST(RegionSampling, SeedOffTheTrustedSurfaceIsRefused) {
  const PlaneField plane{{0, 0, 0}, {0, 0, 1}, Box{{-1, -1, -1}, {1, 0.01, 1}}};
  RegionSpec spec;
  spec.text = "disc:0.03";
  EXPECT_THROW(SampleRegion(FieldQueryOf(plane), {0, 0.5, 0}, spec, CoverageOptions{}), InputError);
}

TEST(RegionParsing, FormsAndErrors) {
  EXPECT_EQ(ParseRegion("disc:0.03", "--region").kind, RegionKind::kDisc);
  EXPECT_DOUBLE_EQ(ParseRegion("disc:0.03", "--region").radius, 0.03);
  EXPECT_EQ(ParseRegion("face", "--region").kind, RegionKind::kFace);
  EXPECT_EQ(ParseRegion("polygon:roi.csv", "--region").kind, RegionKind::kPolygon);
  for (const char* bad : {"disc", "disc:", "disc:-1", "disc:0.03m", "disc:nan", "face:1", "polygon:", "circle:3"}) {
    try {
      (void)ParseRegion(bad, "--region");
      ADD_FAILURE() << bad << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("expected disc:R"), std::string::npos) << e.what();
    }
  }
  CoverageOptions options;
  options.stepover = 0.011;  // more than twice the 5 mm footprint: gaps
  EXPECT_THROW(options.Validate(), InputError);
}

TEST(CoveragePath, RasterCoversASphereCap) {
  const SphereField sphere{{0.0, 0.0, 0.0}, 0.06, std::nullopt};
  const RegionSpec spec = Disc(0.03);
  const CoverageOptions options;
  const SurfaceRegion region = SampleRegion(FieldQueryOf(sphere), {0.0, 0.0, 0.06}, spec, options);
  const CoveragePath path = PlanCoveragePath(FieldQueryOf(sphere), region, options);
  EXPECT_GE(path.passes, 10);
  std::size_t outside = 0;
  for (std::size_t k = 0; k < path.points.size(); ++k) {
    const Eigen::Vector3d& p = path.points[k];
    EXPECT_NEAR(p.norm(), 0.06, 2e-5);
    if (0.06 * std::acos(p.z() / p.norm()) > 0.03 + options.trace_step) ++outside;
    if (k > 0) {
      EXPECT_LE((p - path.points[k - 1]).norm(), 2.0 * options.trace_step + 1e-9);
    }
  }
  EXPECT_LE(static_cast<double>(outside), 0.02 * static_cast<double>(path.points.size()));
  EXPECT_GE(CoveredFraction(SphereCap({0, 0, 0}, 0.06, 0.03), path.points, options.footprint_radius), 0.995);
}

TEST(CoveragePath, RasterAcrossACylinderFollowsItsCurvature) {
  const CylinderField cylinder{{0, 0, 0}, {1, 0, 0}, 0.05, std::nullopt};
  const RegionSpec spec = Disc(0.03);
  CoverageOptions options;
  options.raster_dir = {0, 1, 0};  // across the axis: passes run around the cylinder
  const SurfaceRegion region = SampleRegion(FieldQueryOf(cylinder), {0, 0, 0.05}, spec, options);
  const CoveragePath path = PlanCoveragePath(FieldQueryOf(cylinder), region, options);
  // Each pass lies in a plane x = const, on the cylinder.
  double max_x_spread = 0.0;
  std::size_t pass_start = 0;
  for (std::size_t k = 0; k <= path.points.size(); ++k) {
    const bool end = k == path.points.size() || path.phases[k] != TrajectoryPhase::kContact;
    if (k < path.points.size()) {
      EXPECT_NEAR(std::hypot(path.points[k].y(), path.points[k].z()), 0.05, 2e-5);
    }
    if (!end) continue;
    double lo = 1e9, hi = -1e9;
    for (std::size_t j = pass_start; j < k; ++j) lo = std::min(lo, path.points[j].x()), hi = std::max(hi, path.points[j].x());
    if (k > pass_start + 1) max_x_spread = std::max(max_x_spread, hi - lo);
    pass_start = k + 1;
  }
  EXPECT_LT(max_x_spread, 1e-6);
  // The true region: the cylinder's geodesic disc, (x, arc) within R, unrolled.
  TrueRegion truth;
  for (int i = -300; i <= 300; ++i) {
    for (int j = -300; j <= 300; ++j) {
      const double x = 0.03 * i / 300.0, arc = 0.03 * j / 300.0;
      if (x * x + arc * arc > 0.03 * 0.03) continue;
      truth.points.emplace_back(x, 0.05 * std::sin(arc / 0.05), 0.05 * std::cos(arc / 0.05));
      truth.weights.push_back(1.0);
    }
  }
  EXPECT_GE(CoveredFraction(truth, path.points, options.footprint_radius), 0.995);
}

TEST(CoveragePath, SpiralOnATorusCoversItsDiscWithoutCrossingTheHole) {
  const TorusField torus{{0, 0, 0}, 0.08, 0.03, std::nullopt};
  const RegionSpec spec = Disc(0.03);
  CoverageOptions options;
  options.pattern = CoveragePattern::kSpiral;
  const Eigen::Vector3d top(0.08, 0.0, 0.03);  // the top of the tube
  const SurfaceRegion region = SampleRegion(FieldQueryOf(torus), top, spec, options);
  const CoveragePath path = PlanCoveragePath(FieldQueryOf(torus), region, options);
  EXPECT_LE(path.passes, 3);  // one spiral, broken only where it grazes the disc's border
  for (std::size_t k = 0; k < path.points.size(); ++k) {
    EXPECT_NEAR(torus.Evaluate(path.points[k]).gamma, 0.0, 2e-5);
    EXPECT_GT(std::hypot(path.points[k].x(), path.points[k].y()), 0.08 - 0.03 + 0.005);  // never over the hole
    if (k > 0) {
      EXPECT_LE((path.points[k] - path.points[k - 1]).norm(), 2.0 * options.trace_step + 1e-9);
    }
  }
  // The true region, on a fine (u, v) grid with the torus's area element: the points whose chord to the top
  // is within 0.9 R (a geodesic is at least its chord, so all lie inside the disc).
  TrueRegion truth;
  for (int i = 0; i < 600; ++i) {
    for (int j = 0; j < 600; ++j) {
      const double u = -0.5 + 1.0 * (i + 0.5) / 600.0, v = -std::numbers::pi / 2 + std::numbers::pi * (j + 0.5) / 600.0;
      const Eigen::Vector3d q((0.08 + 0.03 * std::cos(v)) * std::cos(u), (0.08 + 0.03 * std::cos(v)) * std::sin(u),
                              0.03 * std::sin(v));
      if ((q - top).norm() > 0.9 * 0.03) continue;
      truth.points.push_back(q);
      truth.weights.push_back(0.08 + 0.03 * std::cos(v));
    }
  }
  ASSERT_GT(truth.points.size(), 1000u);
  EXPECT_GE(CoveredFraction(truth, path.points, options.footprint_radius), 0.995);
}

TEST(Program, TracksTheCoveragePathInContactAndLifts) {
  const SphereField sphere{{0.0, 0.0, 0.0}, 0.06, std::nullopt};
  const RegionSpec spec = Disc(0.02);
  const CoverageOptions options;
  const SurfaceRegion region = SampleRegion(FieldQueryOf(sphere), {0.0, 0.0, 0.06}, spec, options);
  const CoveragePath path = PlanCoveragePath(FieldQueryOf(sphere), region, options);
  const ProgramOptions program;
  Lmds<SphereField> lmds(sphere, path.points.front(), ProgramLmdsOptions(LmdsOptions{}, program));
  const PlannedTrajectory traj = IntegrateProgram(lmds, {0.01, 0.0, 0.11}, path, program);
  ASSERT_TRUE(traj.reached) << StopReasonName(traj.stop);
  // Phases run approach, then contact and turns, then retract, each once in that order.
  int last = 0;
  bool saw_turn = false;
  for (const auto& s : traj.samples) {
    const int order = s.phase == TrajectoryPhase::kApproach ? 0 : s.phase == TrajectoryPhase::kRetract ? 2 : 1;
    EXPECT_GE(order, last);
    last = order;
    saw_turn = saw_turn || s.phase == TrajectoryPhase::kTurn;
    EXPECT_NEAR(s.q.norm(), 1.0, 1e-9);
    // The tool axis (R_base_tool's z column) points into the surface.
    EXPECT_NEAR((s.q.toRotationMatrix().col(2) + s.n).norm(), 0.0, 1e-9);
    if (s.phase == TrajectoryPhase::kContact || s.phase == TrajectoryPhase::kTurn) {
      EXPECT_NEAR(s.gamma, 0.0, 3e-4);
      EXPECT_LE((s.v - s.n * s.n.dot(s.v)).norm(), program.feed_headroom * program.feed + 1e-6);
    }
  }
  EXPECT_TRUE(saw_turn);
  EXPECT_EQ(last, 2);
  EXPECT_NEAR(traj.samples.back().gamma, program.retract_height, 1e-6);
  // The contact samples cover the cap, and the program lasts about its length over the feed.
  EXPECT_GE(CoveredFraction(SphereCap({0, 0, 0}, 0.06, 0.02), OnPhases(traj), options.footprint_radius), 0.99);
  const double contact_time = static_cast<double>(OnPhases(traj).size()) * 1e-3;
  EXPECT_GT(contact_time, 0.95 * path.length() / program.feed);
  EXPECT_LT(contact_time, 1.3 * path.length() / program.feed);
}

}  // namespace
}  // namespace glide

namespace glide {
namespace {

TEST(CoveragePath, SpiralIsArchimedeanWithTheStepover) {
  const PlaneField plane{{0, 0, 0}, {0, 0, 1}, std::nullopt};
  const RegionSpec spec = Disc(0.03);
  CoverageOptions options;
  options.pattern = CoveragePattern::kSpiral;
  const SurfaceRegion region = SampleRegion(FieldQueryOf(plane), {0, 0, 0}, spec, options);
  const CoveragePath path = PlanCoveragePath(FieldQueryOf(plane), region, options);
  double phi = 0.0, worst = 0.0;
  for (std::size_t k = 1; k < path.points.size(); ++k) {
    const Eigen::Vector3d& a = path.points[k - 1];
    const Eigen::Vector3d& b = path.points[k];
    if (a.head<2>().norm() < 1e-9) continue;
    phi += std::remainder(std::atan2(b.y(), b.x()) - std::atan2(a.y(), a.x()), 2.0 * std::numbers::pi);
    if (std::abs(phi) > 2.0 * std::numbers::pi && b.head<2>().norm() < 0.024) {  // the spiral, not its rim turn
      worst = std::max(worst, std::abs(b.head<2>().norm() - options.footprint_radius * std::abs(phi) / (2.0 * std::numbers::pi)));
    }
  }
  EXPECT_LT(worst, 0.5 * options.footprint_radius);
  // It ends with a turn min(W, S)/2 inside the disc's rim.
  for (std::size_t k = path.points.size() - 150; k < path.points.size(); ++k) {
    EXPECT_NEAR(path.points[k].head<2>().norm(), 0.03 - 0.5 * options.footprint_radius, 0.002);
  }
  // A spiral is for discs.
  RegionSpec face;
  face.kind = RegionKind::kFace;
  face.text = "face";
  const SurfaceRegion whole = SampleRegion(FieldQueryOf(PlaneField{{0, 0, 0}, {0, 0, 1}, Box{{-0.05, -0.05, -1}, {0.05, 0.05, 1}}}),
                                           {0, 0, 0}, face, options);
  EXPECT_THROW(PlanCoveragePath(FieldQueryOf(plane), whole, options), InputError);
}

}  // namespace
}  // namespace glide
