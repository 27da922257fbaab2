#include "surface/field_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <unordered_map>
#include <unordered_set>

#include <fmt/format.h>

#include "io/error.h"
#include "surface/level_set.h"
#include "surface/observed_space.h"

namespace glide {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct MeshSamples {
  Eigen::Matrix3Xd points;   // 3 x S
  Eigen::Matrix3Xd normals;  // 3 x S, interpolated vertex normals (unit)
};

// Area-weighted vertex normals (unit; zero for isolated vertices).
Eigen::Matrix3Xd VertexNormals(const TriangleMesh& mesh) {
  Eigen::Matrix3Xd normals = Eigen::Matrix3Xd::Zero(3, mesh.vertices.cols());
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    const auto t = mesh.triangles.col(f);
    const Eigen::Vector3d n = (mesh.vertices.col(t(1)) - mesh.vertices.col(t(0)))
                                  .cross(mesh.vertices.col(t(2)) - mesh.vertices.col(t(0)));
    for (int c = 0; c < 3; ++c) normals.col(t(c)) += n;  // |n| = 2 * area: area weighting
  }
  for (Eigen::Index v = 0; v < normals.cols(); ++v) {
    const double norm = normals.col(v).norm();
    if (norm > 0.0) normals.col(v) /= norm;
  }
  return normals;
}

// `count` points uniformly distributed over the mesh's area, with interpolated normals.
MeshSamples SampleMesh(const TriangleMesh& mesh, int count, std::mt19937_64& rng) {
  const Eigen::Matrix3Xd vertex_normals = VertexNormals(mesh);
  std::vector<double> areas(static_cast<std::size_t>(mesh.triangles.cols()));
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    const auto t = mesh.triangles.col(f);
    areas[static_cast<std::size_t>(f)] = 0.5 * (mesh.vertices.col(t(1)) - mesh.vertices.col(t(0)))
                                                   .cross(mesh.vertices.col(t(2)) - mesh.vertices.col(t(0)))
                                                   .norm();
  }
  MeshSamples samples;
  if (std::all_of(areas.begin(), areas.end(), [](double a) { return a <= 0.0; })) return samples;
  std::discrete_distribution<Eigen::Index> pick(areas.begin(), areas.end());
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  samples.points.resize(3, count);
  samples.normals.resize(3, count);
  for (int s = 0; s < count; ++s) {
    const auto t = mesh.triangles.col(pick(rng));
    const double r1 = std::sqrt(unit(rng)), r2 = unit(rng);
    const double wa = 1.0 - r1, wb = r1 * (1.0 - r2), wc = r1 * r2;
    samples.points.col(s) = wa * mesh.vertices.col(t(0)) + wb * mesh.vertices.col(t(1)) + wc * mesh.vertices.col(t(2));
    Eigen::Vector3d n = wa * vertex_normals.col(t(0)) + wb * vertex_normals.col(t(1)) + wc * vertex_normals.col(t(2));
    if (n.norm() > 0.0) n.normalize();
    samples.normals.col(s) = n;
  }
  return samples;
}

// Border (single-face) edges and their vertices: a closest point on one of them means the
// query lies beyond the mesh's edge, where an open patch says nothing.
class Border {
 public:
  explicit Border(const TriangleMesh& mesh) : mesh_(mesh) {
    std::unordered_map<std::uint64_t, int> count;
    for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
      for (int e = 0; e < 3; ++e) ++count[Key(mesh.triangles(e, f), mesh.triangles((e + 1) % 3, f))];
    }
    for (const auto& [key, n] : count) {
      if (n != 1) continue;
      edges_.insert(key);
      vertices_.insert(static_cast<int>(key >> 32));
      vertices_.insert(static_cast<int>(key & 0xFFFFFFFFu));
    }
  }
  [[nodiscard]] bool Beyond(const ClosestPoint& cp) const {
    if (!cp.found || cp.triangle < 0) return false;
    const auto t = mesh_.triangles.col(cp.triangle);
    if (cp.feature == MeshFeature::kEdge) {
      return edges_.count(Key(t(cp.feature_index), t((cp.feature_index + 1) % 3))) > 0;
    }
    if (cp.feature == MeshFeature::kVertex) return vertices_.count(t(cp.feature_index)) > 0;
    return false;
  }

 private:
  static std::uint64_t Key(int a, int b) {
    return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | static_cast<std::uint32_t>(std::max(a, b));
  }
  const TriangleMesh& mesh_;
  std::unordered_set<std::uint64_t> edges_;
  std::unordered_set<int> vertices_;
};

double Angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double na = a.norm(), nb = b.norm();
  if (na == 0.0 || nb == 0.0) return 90.0;
  return std::acos(std::clamp(a.dot(b) / (na * nb), -1.0, 1.0)) * 180.0 / M_PI;
}

}  // namespace

ErrorSummary Summarize(const std::vector<double>& values) {
  ErrorSummary s;
  s.count = static_cast<Eigen::Index>(values.size());
  if (values.empty()) {
    s.mean = s.rms = s.p95_abs = s.max_abs = kNaN;
    return s;
  }
  double sum = 0.0, sum_sq = 0.0;
  std::vector<double> abs_values;
  abs_values.reserve(values.size());
  for (double v : values) {
    sum += v;
    sum_sq += v * v;
    abs_values.push_back(std::abs(v));
  }
  const double n = static_cast<double>(values.size());
  s.mean = sum / n;
  s.rms = std::sqrt(sum_sq / n);
  // p95 by the nearest-rank method.
  const auto rank = static_cast<std::size_t>(std::ceil(0.95 * n)) - 1;
  std::nth_element(abs_values.begin(), abs_values.begin() + static_cast<std::ptrdiff_t>(rank), abs_values.end());
  s.p95_abs = abs_values[rank];
  s.max_abs = *std::max_element(abs_values.begin(), abs_values.end());
  return s;
}

Eigen::AlignedBox3d MetricsBox(const SurfaceCloud& cloud, const DistanceField& field, double margin_m,
                               const char* what_cloud, const char* what_field) {
  if (field.size() == 0) throw InputError(fmt::format("{}: the field has no support vectors", what_field));
  Eigen::AlignedBox3d box;
  Eigen::Index finite = 0, inside = 0;
  const TrustedRegion& region = field.trusted_region();
  const bool has_region = (region.half_extent.array() > 0.0).all();
  Eigen::AlignedBox3d sv_box;
  for (const FieldLevel& level : field.levels()) {
    // Each level reaches about 3 of its own widths beyond its support vectors.
    for (Eigen::Index i = 0; i < level.support_vectors.cols(); ++i) {
      const Eigen::Vector3d p = level.support_vectors.col(i);
      sv_box.extend(Eigen::Vector3d(p.array() - 3.0 * level.sigma));
      sv_box.extend(Eigen::Vector3d(p.array() + 3.0 * level.sigma));
    }
  }
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d p = cloud.points.col(i);
    if (!p.allFinite()) continue;
    ++finite;
    box.extend(p);
    if (has_region ? field.InDomain(p) : sv_box.contains(p)) ++inside;
  }
  if (finite == 0) throw InputError(fmt::format("{}: the cloud has no finite points", what_cloud));
  if (2 * inside < finite) {
    throw InputError(fmt::format(
        "{} and {} do not overlap: only {} of {} points lie where the field was trained (different frames?)",
        what_field, what_cloud, inside, finite));
  }
  box.min().array() -= margin_m;
  box.max().array() += margin_m;
  return box;
}

TriangleMesh ExtractZeroSet(const DistanceField& field, const Eigen::AlignedBox3d& box, double step_m) {
  return ExtractLevelSet(
      [&](const Eigen::Matrix3Xd& points, Eigen::VectorXd& values) {
        std::vector<FieldSample> samples;
        field.EvaluateBatch(points, samples);
        values.resize(points.cols());
        for (Eigen::Index i = 0; i < points.cols(); ++i) values(i) = samples[static_cast<std::size_t>(i)].gamma;
      },
      box, step_m);
}

namespace {

// On the seen surface of a field with an observed space (a subset of its trusted space).
bool SeenSurface(const DistanceField& field, const Eigen::Vector3d& x) {
  return field.InDomain(x) && field.observed_space()->OnSeenSurface(x);
}

double TriangleArea(const TriangleMesh& mesh, Eigen::Index f) {
  const auto t = mesh.triangles.col(f);
  return 0.5 * (mesh.vertices.col(t(1)) - mesh.vertices.col(t(0)))
                   .cross(mesh.vertices.col(t(2)) - mesh.vertices.col(t(0)))
                   .norm();
}

// The triangles of `mesh` whose centroid `keep` accepts, with only the vertices they use.
template <typename Keep>
TriangleMesh KeepTriangles(const TriangleMesh& mesh, Keep keep) {
  std::vector<Eigen::Index> kept;
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    const auto t = mesh.triangles.col(f);
    const Eigen::Vector3d centroid =
        (mesh.vertices.col(t(0)) + mesh.vertices.col(t(1)) + mesh.vertices.col(t(2))) / 3.0;
    if (keep(centroid)) kept.push_back(f);
  }
  std::vector<int> remap(static_cast<std::size_t>(mesh.vertices.cols()), -1);
  TriangleMesh out;
  out.triangles.resize(3, static_cast<Eigen::Index>(kept.size()));
  int used = 0;
  for (std::size_t k = 0; k < kept.size(); ++k) {
    for (int c = 0; c < 3; ++c) {
      int& v = remap[static_cast<std::size_t>(mesh.triangles(c, kept[k]))];
      if (v < 0) v = used++;
      out.triangles(c, static_cast<Eigen::Index>(k)) = v;
    }
  }
  out.vertices.resize(3, used);
  for (std::size_t v = 0; v < remap.size(); ++v) {
    if (remap[v] >= 0) out.vertices.col(remap[v]) = mesh.vertices.col(static_cast<Eigen::Index>(v));
  }
  return out;
}

// Which of `points` (on the reference) options.part measures: seen = on the field's seen
// surface (within the lateral radius of a point it was fitted to) and, with cameras,
// visible from one of them.
std::vector<bool> MeasuredMask(const DistanceField& field, const MeshScene& reference, const Eigen::Matrix3Xd& points,
                               const FieldMetricsOptions& options) {
  const bool seen_part = options.part == MeasuredPart::kSeen;
  std::vector<bool> mask(static_cast<std::size_t>(points.cols()), seen_part);
  const ObservedSpace* observed = field.observed_space();
  if (observed == nullptr) return mask;
  std::vector<bool> visible;
  if (!observed->cameras().empty()) {
    visible = VisibleFromCameras(observed->cameras(), reference, points, options.visibility_tolerance_m);
  }
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const bool seen = SeenSurface(field, points.col(i)) && (visible.empty() || visible[static_cast<std::size_t>(i)]);
    mask[static_cast<std::size_t>(i)] = seen == seen_part;
  }
  return mask;
}

// For each of `query` (indices into the samples): no sample within `radius` has a normal more
// than `max_deg` from its own. A hash grid of cell `radius` finds the neighbours.
std::vector<bool> SmoothMask(const MeshSamples& samples, const std::vector<Eigen::Index>& query, double radius,
                             double max_deg) {
  const auto cell_of = [radius](const Eigen::Vector3d& p) {
    return Eigen::Vector3i(static_cast<int>(std::floor(p.x() / radius)), static_cast<int>(std::floor(p.y() / radius)),
                           static_cast<int>(std::floor(p.z() / radius)));
  };
  const auto key = [](const Eigen::Vector3i& c) {
    return (static_cast<std::uint64_t>(c.x() & 0x1FFFFF)) | (static_cast<std::uint64_t>(c.y() & 0x1FFFFF) << 21) |
           (static_cast<std::uint64_t>(c.z() & 0x1FFFFF) << 42);
  };
  std::unordered_map<std::uint64_t, std::vector<Eigen::Index>> grid;
  for (Eigen::Index s = 0; s < samples.points.cols(); ++s) grid[key(cell_of(samples.points.col(s)))].push_back(s);
  const double min_cos = std::cos(max_deg * M_PI / 180.0), r2 = radius * radius;
  std::vector<bool> smooth(query.size(), true);
  for (std::size_t q = 0; q < query.size(); ++q) {
    const Eigen::Vector3d p = samples.points.col(query[q]);
    const Eigen::Vector3d n = samples.normals.col(query[q]);
    const Eigen::Vector3i c = cell_of(p);
    for (int dz = -1; dz <= 1 && smooth[q]; ++dz) {
      for (int dy = -1; dy <= 1 && smooth[q]; ++dy) {
        for (int dx = -1; dx <= 1 && smooth[q]; ++dx) {
          const auto it = grid.find(key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == grid.end()) continue;
          for (Eigen::Index s : it->second) {
            if ((samples.points.col(s) - p).squaredNorm() <= r2 && samples.normals.col(s).dot(n) < min_cos) {
              smooth[q] = false;
              break;
            }
          }
        }
      }
    }
  }
  return smooth;
}

void CheckMetricsOptions(const FieldMetricsOptions& options) {
  if (!(options.band_m > 0.0) || options.surface_samples < 1 || !(options.coverage_tolerance_m > 0.0) ||
      !(options.smooth_radius_m > 0.0) || !(options.smooth_max_deg > 0.0) || !(options.visibility_tolerance_m >= 0.0)) {
    throw InputError(fmt::format("ComputeFieldMetrics: band {} m, {} samples, coverage tolerance {} m, smooth radius {} "
                                 "m and angle {} deg must be positive, visibility tolerance {} m not negative",
                                 options.band_m, options.surface_samples, options.coverage_tolerance_m,
                                 options.smooth_radius_m, options.smooth_max_deg, options.visibility_tolerance_m));
  }
}

// 1. Gamma at the reference's vertices in the box, in the measured part.
void VertexMetrics(const DistanceField& field, const MeshScene& reference, const Eigen::AlignedBox3d& box,
                   const FieldMetricsOptions& options, const char* what_reference, FieldMetrics& m) {
  const TriangleMesh& mesh = reference.mesh();
  std::vector<Eigen::Index> in_box;
  for (Eigen::Index v = 0; v < mesh.vertices.cols(); ++v) {
    if (box.contains(mesh.vertices.col(v))) in_box.push_back(v);
  }
  if (in_box.empty()) {
    throw InputError(fmt::format("{}: no vertex lies in the cloud's box [{:.3f},{:.3f},{:.3f}]-[{:.3f},{:.3f},{:.3f}] m "
                                 "(different frames?)",
                                 what_reference, box.min().x(), box.min().y(), box.min().z(), box.max().x(),
                                 box.max().y(), box.max().z()));
  }
  Eigen::Matrix3Xd box_vertices(3, static_cast<Eigen::Index>(in_box.size()));
  for (std::size_t i = 0; i < in_box.size(); ++i) box_vertices.col(static_cast<Eigen::Index>(i)) = mesh.vertices.col(in_box[i]);
  const std::vector<bool> measured = MeasuredMask(field, reference, box_vertices, options);
  Eigen::Matrix3Xd vertex_points(3, std::count(measured.begin(), measured.end(), true));
  Eigen::Index k = 0;
  for (Eigen::Index i = 0; i < box_vertices.cols(); ++i) {
    if (measured[static_cast<std::size_t>(i)]) vertex_points.col(k++) = box_vertices.col(i);
  }
  std::vector<FieldSample> values;
  field.EvaluateBatch(vertex_points, values);
  for (const auto& s : values) m.vertex_gamma.push_back(s.gamma);
  m.gamma_at_vertices = Summarize(m.vertex_gamma);
}

// The columns `index` of `samples`.
MeshSamples Select(const MeshSamples& samples, const std::vector<Eigen::Index>& index) {
  MeshSamples out;
  out.points.resize(3, static_cast<Eigen::Index>(index.size()));
  out.normals.resize(3, static_cast<Eigen::Index>(index.size()));
  for (std::size_t i = 0; i < index.size(); ++i) {
    out.points.col(static_cast<Eigen::Index>(i)) = samples.points.col(index[i]);
    out.normals.col(static_cast<Eigen::Index>(i)) = samples.normals.col(index[i]);
  }
  return out;
}

// 2. Reference samples in the box and in the measured part: normals (where the reference is
//    smooth), band errors. Returns the measured samples (for the coverage).
MeshSamples SampleMetrics(const DistanceField& field, const MeshScene& reference, const Eigen::AlignedBox3d& box,
                          const FieldMetricsOptions& options, std::mt19937_64& rng, FieldMetrics& m) {
  const MeshSamples all = SampleMesh(reference.mesh(), options.surface_samples, rng);
  std::vector<Eigen::Index> box_index;
  for (Eigen::Index s = 0; s < all.points.cols(); ++s) {
    if (box.contains(all.points.col(s))) box_index.push_back(s);
  }
  const MeshSamples in_box_samples = Select(all, box_index);
  m.samples_in_box = in_box_samples.points.cols();
  const std::vector<bool> measured = MeasuredMask(field, reference, in_box_samples.points, options);
  std::vector<Eigen::Index> keep;
  for (Eigen::Index s = 0; s < in_box_samples.points.cols(); ++s) {
    if (measured[static_cast<std::size_t>(s)]) keep.push_back(s);
  }
  m.measured_samples = static_cast<Eigen::Index>(keep.size());
  const MeshSamples ref = Select(in_box_samples, keep);
  const std::vector<bool> smooth = SmoothMask(in_box_samples, keep, options.smooth_radius_m, options.smooth_max_deg);
  std::vector<FieldSample> values;
  field.EvaluateBatch(ref.points, values);
  for (Eigen::Index i = 0; i < ref.points.cols(); ++i) {
    if (!smooth[static_cast<std::size_t>(i)]) continue;
    m.normal_angle_deg.push_back(Angle(values[static_cast<std::size_t>(i)].gradient, ref.normals.col(i)));
  }
  m.smooth_samples = static_cast<Eigen::Index>(m.normal_angle_deg.size());
  m.normal_deg = Summarize(m.normal_angle_deg);

  std::uniform_real_distribution<double> offset(-options.band_m, options.band_m);
  Eigen::Matrix3Xd probes(3, ref.points.cols());
  for (Eigen::Index i = 0; i < ref.points.cols(); ++i) probes.col(i) = ref.points.col(i) + offset(rng) * ref.normals.col(i);
  const Eigen::VectorXd sd = reference.SignedDistanceBatch(probes, 2.0 * options.band_m);
  field.EvaluateBatch(probes, values);
  for (Eigen::Index i = 0; i < probes.cols(); ++i) {
    if (std::isfinite(sd(i)) && std::abs(sd(i)) <= options.band_m) {
      m.band_error.push_back(values[static_cast<std::size_t>(i)].gamma - sd(i));
    }
  }
  m.band = Summarize(m.band_error);
  return ref;
}

// 3b. The distances between the zero set and the reference, both ways (each without the
//     points whose closest point lies beyond the other's border), and the coverage of the
//     measured reference samples `ref_points`.
void DistanceMetrics(const MeshScene& reference, const Eigen::Matrix3Xd& ref_points, const FieldMetricsOptions& options,
                     std::mt19937_64& rng, FieldMetrics& m) {
  const Border reference_border(reference.mesh());
  const MeshScene zero_scene(m.zero_set, "zero set");
  const Border zero_border(zero_scene.mesh());

  const MeshSamples zero_samples = SampleMesh(m.zero_set, options.surface_samples, rng);
  std::vector<ClosestPoint> closest;
  std::vector<double> zero_to_ref, ref_to_zero;
  if (zero_samples.points.cols() > 0) {
    reference.ClosestBatch(zero_samples.points, closest);
    for (const auto& cp : closest) {
      if (cp.found && !reference_border.Beyond(cp)) zero_to_ref.push_back(cp.distance);
    }
  }
  zero_scene.ClosestBatch(ref_points, closest);
  Eigen::Index covered = 0;
  for (const auto& cp : closest) {
    if (cp.found && cp.distance <= options.coverage_tolerance_m) ++covered;
    if (cp.found && !zero_border.Beyond(cp)) ref_to_zero.push_back(cp.distance);
  }
  if (ref_points.cols() > 0) m.coverage = static_cast<double>(covered) / static_cast<double>(ref_points.cols());
  m.zero_to_reference = Summarize(zero_to_ref);
  m.reference_to_zero = Summarize(ref_to_zero);
  double max_d = 0.0, sum_d = 0.0;
  for (double d : zero_to_ref) max_d = std::max(max_d, d), sum_d += d;
  for (double d : ref_to_zero) max_d = std::max(max_d, d), sum_d += d;
  const std::size_t n = zero_to_ref.size() + ref_to_zero.size();
  m.hausdorff_m = n > 0 ? max_d : kNaN;
  m.mean_distance_m = n > 0 ? sum_d / static_cast<double>(n) : kNaN;
}

double MetricsGridStep(const Eigen::AlignedBox3d& box, const FieldMetricsOptions& options) {
  return options.grid_step_m > 0.0 ? options.grid_step_m : std::max(0.0005, box.sizes().maxCoeff() / 120.0);
}

}  // namespace

TriangleMesh MetricsZeroSet(const DistanceField& field, const Eigen::AlignedBox3d& box,
                            const FieldMetricsOptions& options) {
  return ExtractZeroSet(field, box, MetricsGridStep(box, options));
}

FieldMetrics ComputeFieldMetrics(const DistanceField& field, const MeshScene& reference, const Eigen::AlignedBox3d& box,
                                 const FieldMetricsOptions& options, const char* what_reference,
                                 const TriangleMesh* zero_set) {
  if (field.size() == 0) throw InputError("ComputeFieldMetrics: the field has no support vectors");
  CheckMetricsOptions(options);
  FieldMetrics m;
  m.box = box;
  m.part = options.part;
  m.observed = field.observed_space() != nullptr;
  m.reference_triangles = reference.mesh().triangles.cols();
  m.coverage_tolerance_m = options.coverage_tolerance_m;
  std::mt19937_64 rng(options.seed);
  VertexMetrics(field, reference, box, options, what_reference, m);
  const MeshSamples ref = SampleMetrics(field, reference, box, options, rng, m);

  // 3. Zero set against the reference, both ways: the seen part only, the zero set clipped to
  //    the trusted space (where the field extrapolates its zero set is no claim about the part).
  m.grid_step_m = MetricsGridStep(box, options);
  m.hausdorff_m = m.mean_distance_m = m.coverage = kNaN;
  m.zero_to_reference = m.reference_to_zero = Summarize({});
  if (options.part != MeasuredPart::kSeen) return m;
  TriangleMesh extracted;
  if (zero_set == nullptr) extracted = ExtractZeroSet(field, box, m.grid_step_m);
  const TriangleMesh& whole = zero_set != nullptr ? *zero_set : extracted;
  for (Eigen::Index f = 0; f < whole.triangles.cols(); ++f) m.zero_set_area_m2 += TriangleArea(whole, f);
  m.zero_set =
      m.observed ? KeepTriangles(whole, [&field](const Eigen::Vector3d& c) { return SeenSurface(field, c); }) : whole;
  double kept_area = 0.0;
  for (Eigen::Index f = 0; f < m.zero_set.triangles.cols(); ++f) kept_area += TriangleArea(m.zero_set, f);
  m.untrusted_zero_set_area_m2 = std::max(0.0, m.zero_set_area_m2 - kept_area);
  if (ref.points.cols() > 0) m.coverage = 0.0;
  if (m.zero_set.triangles.cols() == 0) return m;
  m.zero_set_vertex_error = reference.SignedDistanceBatch(m.zero_set.vertices);
  DistanceMetrics(reference, ref.points, options, rng, m);
  return m;
}

nlohmann::json FieldMetricsOptions::ToJson() const {
  return {{"part", part == MeasuredPart::kSeen ? "seen" : "unseen"},
          {"band_m", band_m},
          {"surface_samples", surface_samples},
          {"coverage_tolerance_m", coverage_tolerance_m},
          {"grid_step_m", grid_step_m},
          {"visibility_tolerance_m", visibility_tolerance_m},
          {"smooth_radius_m", smooth_radius_m},
          {"smooth_max_deg", smooth_max_deg},
          {"seed", seed}};
}

}  // namespace glide
