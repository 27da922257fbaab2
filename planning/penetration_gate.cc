#include "planning/penetration_gate.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "io/error.h"

namespace glide {
namespace {

std::string Point(const Eigen::Vector3d& x) { return fmt::format("({:.4f}, {:.4f}, {:.4f})", x.x(), x.y(), x.z()); }

// The gate's state walking along the trajectory. `lower_bound` is a lower bound on the
// unsigned distance of the current point to the mesh (exact when the last query found
// something); `inside` says which side of the mesh it is on.
class Walker {
 public:
  Walker(const MeshScene& scene, const GateOptions& options, GateReport& report)
      : scene_(scene),
        options_(options),
        report_(report),
        band_(options.tool_radius + (options.search_radius > 0.0 ? options.search_radius : 2.0 * options.tolerance)),
        refresh_(4.0 * band_) {}

  struct Probe {
    bool known = false;            // something found: `signed_distance` is exact
    double signed_distance = 0.0;  // [m], positive outside
    double lower_bound = 0.0;      // on the unsigned distance [m]
  };

  // Closest point within `radius` of x.
  Probe Within(const Eigen::Vector3d& x, double radius) {
    Probe probe;
    const ClosestPoint c = scene_.Closest(x, radius);
    ++report_.closest_queries;
    if (c.found) {
      probe.known = true;
      probe.lower_bound = c.distance;
      const double side = (x - c.point).dot(c.pseudo_normal);
      probe.signed_distance = c.distance == 0.0 ? 0.0 : (side >= 0.0 ? c.distance : -c.distance);
    } else {
      probe.lower_bound = radius;
    }
    return probe;
  }

  // Signed distance of a point that may lie within the band. `upper_bound` bounds its
  // unsigned distance from above (the previous sample's distance plus the step), which
  // shrinks the search; without one the search reaches refresh_ = 4 x band and, if that
  // misses, the whole mesh, so that the samples after it are skipped by the Lipschitz bound
  // (|d(y)| >= |d(x)| - |y - x|) instead of queried again.
  Probe Query(const Eigen::Vector3d& x, double upper_bound) {
    const double tight = upper_bound * (1.0 + 1e-6) + 1e-7;
    if (tight < refresh_) {
      const Probe p = Within(x, tight);
      if (p.known) return p;  // else float rounding beat the bound: search the full radius
    }
    const Probe p = Within(x, refresh_);
    if (p.known) return p;
    return Within(x, 1e30);  // far away: the exact distance lets many samples be skipped
  }

  // Unbounded signed distance, for the first sample and for violations beyond the band.
  double Exact(const Eigen::Vector3d& x) {
    ++report_.closest_queries;
    const double d = scene_.SignedDistance(x);
    return std::isnan(d) ? 0.0 : d;
  }

  void Violation(GateViolation kind, double depth, int sample, const Eigen::Vector3d& where) {
    report_.penetration_free = false;
    // A pass-through outranks a depth; among equal kinds the deeper one is reported.
    const bool worse = report_.violation == GateViolation::kNone ||
                       (kind == GateViolation::kSegmentPassesThrough &&
                        report_.violation != GateViolation::kSegmentPassesThrough) ||
                       (kind == report_.violation && depth > report_.worst_depth_m);
    if (worse) {
      report_.violation = kind;
      report_.worst_depth_m = depth;
      report_.worst_sample = sample;
      report_.worst_point = where;
    }
  }

  void Depth(double clearance, int sample, const Eigen::Vector3d& where) {
    if (-clearance > options_.tolerance) Violation(GateViolation::kSampleTooDeep, -clearance, sample, where);
    if (report_.violation == GateViolation::kNone && -clearance > report_.worst_depth_m) {
      report_.worst_depth_m = -clearance;  // deepest, within tolerance
      report_.worst_sample = sample;
      report_.worst_point = where;
    }
  }

  void Run(const std::vector<TrajectorySample>& samples) {
    const double r_tool = options_.tool_radius;
    report_.min_clearance_m = std::numeric_limits<double>::infinity();
    // First sample: its side must be known even if it is far from the mesh.
    Eigen::Vector3d x = samples[0].x;
    Probe here = Query(x, std::numeric_limits<double>::infinity());
    if (!here.known) {
      const double d = Exact(x);
      here.signed_distance = d;
      here.lower_bound = std::max(refresh_, std::abs(d));
    }
    bool inside = here.signed_distance < 0.0;
    Record(0, x, here, inside);

    for (std::size_t i = 0; i + 1 < samples.size(); ++i) {
      const Eigen::Vector3d& y = samples[i + 1].x;
      const Eigen::Vector3d step = y - x;
      const double length = step.norm();
      const int index = static_cast<int>(i);
      // Next sample: the previous distance minus the step bounds its distance below
      // (skip the query while that stays beyond the band), plus the step bounds it above.
      Probe next;
      const double lower = here.lower_bound - length;
      if (lower > band_) {
        next.lower_bound = lower;
      } else {
        next = Query(y, here.known ? here.lower_bound + length : std::numeric_limits<double>::infinity());
      }
      // Segment: the balls of radius d(x) and d(y) around its ends hold no surface and
      // cover it when d(x) + d(y) > |y - x|; otherwise cast rays along it.
      if (length > 0.0 && here.lower_bound + next.lower_bound <= length) {
        inside = WalkSegment(x, step / length, length, inside, index);
      }
      if (next.known) inside = next.signed_distance < 0.0;
      // Long segments near the mesh: interior points every `tolerance`, so a chord that
      // dips below a curved surface (or a tool ball that clips a corner) is seen.
      if (length > options_.tolerance && here.lower_bound <= length + band_) {
        const int pieces = static_cast<int>(std::ceil(length / options_.tolerance));
        for (int k = 1; k < pieces; ++k) {
          const Eigen::Vector3d z = x + step * (static_cast<double>(k) / pieces);
          const Probe p = Query(z, std::numeric_limits<double>::infinity());
          if (p.known) Depth(p.signed_distance - r_tool, index, z);
        }
      }
      x = y;
      here = next;
      Record(index + 1, x, here, inside);
    }
  }

 private:
  void Record(int index, const Eigen::Vector3d& x, const Probe& p, bool inside) {
    ++report_.samples;
    const double r_tool = options_.tool_radius;
    double clearance;
    if (p.known) {
      clearance = p.signed_distance - r_tool;
    } else if (!inside) {
      clearance = p.lower_bound - r_tool;  // at least this far above
    } else {
      clearance = -std::max(std::abs(Exact(x)), p.lower_bound) - r_tool;  // inside, beyond the search: how deep
    }
    if (clearance < report_.min_clearance_m) {
      report_.min_clearance_m = clearance;
      report_.min_clearance_sample = index;
    }
    Depth(clearance, index, x);
  }

  // Ray casts along the segment; returns the side at its end. Every entry followed by an
  // exit through an opposite face within the segment is a pass-through; an entry and exit
  // through similar faces (a chord under a curved face) is judged by the depth of the
  // inside part's midpoint.
  bool WalkSegment(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double length, bool inside,
                   int index) {
    double t = 0.0;
    bool entered = false;
    double t_in = 0.0;
    Eigen::Vector3d n_in = Eigen::Vector3d::Zero();
    for (int guard = 0; guard < 64; ++guard) {
      ++report_.rays;
      const std::optional<RayHit> hit = scene_.Intersect(origin, dir, t, length);
      if (!hit) break;
      const bool entering = dir.dot(hit->normal) < 0.0;
      if (entering) {
        entered = true;
        t_in = hit->t;
        n_in = hit->normal;
        inside = true;
      } else {
        if (entered) {
          const Eigen::Vector3d mid = origin + dir * (0.5 * (t_in + hit->t));
          if (n_in.dot(hit->normal) < options_.through_cosine) {
            const double depth = 0.5 * (hit->t - t_in);
            Violation(GateViolation::kSegmentPassesThrough, std::max(depth, 0.0), index, mid);
          } else {
            const Probe p = Within(mid, 0.5 * (hit->t - t_in) * (1.0 + 1e-6) + 1e-7);
            if (p.known) Depth(p.signed_distance - options_.tool_radius, index, mid);
          }
        }
        entered = false;
        inside = false;
      }
      t = hit->t + 1e-7;  // past this triangle (metres; far below any sample spacing that matters)
      if (t >= length) break;
    }
    return inside;
  }

  const MeshScene& scene_;
  const GateOptions& options_;
  GateReport& report_;
  double band_;     // [m] tool radius + search radius: samples that may lie within it are queried
  double refresh_;  // [m] the search radius of a query without a tighter bound
};

}  // namespace

std::string GateReport::Describe() const {
  if (penetration_free) {
    return fmt::format("penetration-free: {} samples, minimum clearance {:.3f} mm (sample {}), tolerance {:.3f} mm",
                       samples, min_clearance_m * 1e3, min_clearance_sample, tolerance_m * 1e3);
  }
  if (violation == GateViolation::kSegmentPassesThrough) {
    return fmt::format(
        "penetration: the segment from sample {} to sample {} passes through the mesh at {} ({:.3f} mm of it inside "
        "the material), tolerance {:.3f} mm",
        worst_sample, worst_sample + 1, Point(worst_point), 2.0 * worst_depth_m * 1e3, tolerance_m * 1e3);
  }
  return fmt::format("penetration: {:.3f} mm into the mesh at {} (near sample {}), tolerance {:.3f} mm",
                     worst_depth_m * 1e3, Point(worst_point), worst_sample, tolerance_m * 1e3);
}

void ValidateGateOptions(const GateOptions& options) {
  const auto check = [](double value, bool ok, const char* name, const char* what) {
    if (!std::isfinite(value) || !ok) {
      throw InputError(fmt::format("GateOptions.{} must be {}, got {}", name, what, value));
    }
  };
  check(options.tolerance, options.tolerance > 0.0, "tolerance", "a positive number [m]");
  check(options.search_radius, options.search_radius == 0.0 || options.search_radius >= options.tolerance,
        "search_radius", "0 (auto) or at least the tolerance [m]");
  check(options.tool_radius, options.tool_radius >= 0.0, "tool_radius", "a number >= 0 [m]");
  check(options.through_cosine, options.through_cosine >= -1.0 && options.through_cosine <= 1.0, "through_cosine",
        "in [-1, 1]");
}

GateReport CheckPenetration(const MeshScene& scene, const std::vector<TrajectorySample>& samples,
                            const GateOptions& options) {
  ValidateGateOptions(options);
  if (samples.empty()) throw InputError("penetration gate: the trajectory has no samples");
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (!samples[i].x.allFinite()) {
      throw InputError(fmt::format("penetration gate: sample {} has a non-finite position", i));
    }
  }
  GateReport report;
  report.tolerance_m = options.tolerance;
  Walker walker(scene, options, report);
  walker.Run(samples);
  return report;
}

void RequirePenetrationFree(const GateReport& report, const std::string& what) {
  if (!report.penetration_free) throw SafetyError(fmt::format("{} refused by the gate: {}", what, report.Describe()));
}

}  // namespace glide
