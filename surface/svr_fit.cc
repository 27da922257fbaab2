// epsilon-SVR fit of the distance field through libsvm's C API (docs/method.md section 1).

#include "surface/svr_fit.h"

#include <libsvm/svm.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <tuple>
#include <utility>
#include <vector>
#include <memory>
#include <numbers>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "io/error.h"

#if defined(__SSE2__)
#include <pmmintrin.h>
#include <xmmintrin.h>
#define GLIDE_SVR_HAVE_MXCSR 1
#endif

namespace glide {
namespace {

// Times are reported (wall clock) but decide nothing: the budget counts libsvm's solver
// iterations, which are the same on every run for the same input.
double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// The floating-point mode of a fit. The Gaussian kernel of far-apart samples underflows
// into denormals, and whether those are flushed to zero (MXCSR FTZ/DAZ, per thread; Embree
// callers switch it on, see EnableFlushToZero) changes libsvm's iterations and so the
// model. Every fit and its validation run with flushing on, whatever the caller's thread
// had, and the caller's mode is restored afterwards.
class FixedFloatingPointMode {
 public:
  FixedFloatingPointMode() noexcept {
#ifdef GLIDE_SVR_HAVE_MXCSR
    saved_ = _mm_getcsr();
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
#endif
  }
  ~FixedFloatingPointMode() {
#ifdef GLIDE_SVR_HAVE_MXCSR
    _mm_setcsr(saved_);
#endif
  }
  FixedFloatingPointMode(const FixedFloatingPointMode&) = delete;
  FixedFloatingPointMode& operator=(const FixedFloatingPointMode&) = delete;

 private:
  unsigned saved_ = 0;
};

// libsvm reports through one global print function; glide parses the solver's iteration
// count out of it ("optimization finished, #iter = N"), per thread.
thread_local std::string libsvm_output;

void CapturePrint(const char* text) {
  if (libsvm_output.size() < 4096) libsvm_output += text;
}

// Set before every fit, not once: anyone may have installed another print function since
// (libsvm keeps one global), and then the iteration count, hence the budget, would be lost.
void SilenceLibsvm() { svm_set_print_string_function(&CapturePrint); }

long long ParseIterations(const std::string& text) {
  static constexpr const char* kKey = "#iter = ";
  const auto at = text.rfind(kKey);
  if (at == std::string::npos) return 0;
  return std::strtoll(text.c_str() + at + std::strlen(kKey), nullptr, 10);
}

// The paper gives no offsets; with its epsilon = 1 cm every label of an offset below
// 1 cm lies inside the tube (no support vectors, a constant field), so the paper preset
// uses +/-2 cm and +/-5 cm (docs/method.md section 1).
const std::vector<double> kPaperOffsets = {0.02, 0.05};
const std::vector<double> kDefaultShell = {0.03, 0.06, 0.10};
constexpr double kSigmaStep = 1.6;       // ratio between neighbours of auto's sigma ladder
// A candidate must beat the best so far by this fraction of its score: the candidates are
// scored on the same held-out points, and smaller differences would pick costlier models
// (higher C, narrower tube) for nothing.
constexpr double kScoreMargin = 0.02;
constexpr int kSearchPoints = 600;        // surface points of the search subsample, at most
constexpr int kValidationPoints = 1000;   // held-out surface points, at most
constexpr double kMinEpsilon = 1e-4;      // [m] auto's tube never narrower (fit time, no gain)
// Share of auto's work budget kept for the fine level: a fine fit (the crease band's residual,
// a few hundred support vectors) costs about 1e6-2e6 work units, 2 % of the default budget
// pays for all its candidates.
constexpr double kFineShare = 0.02;

void CheckParameters(const SvrParameters& p) {
  if (!(std::isfinite(p.sigma) && p.sigma > 0.0 && p.sigma < 10.0)) {
    throw InputError(fmt::format("SVR: sigma = {} m; expected 0 < sigma < 10", p.sigma));
  }
  if (!(std::isfinite(p.C) && p.C > 0.0)) throw InputError(fmt::format("SVR: C = {}; expected C > 0", p.C));
  if (!(std::isfinite(p.epsilon) && p.epsilon >= 0.0 && p.epsilon < 1.0)) {
    throw InputError(fmt::format("SVR: epsilon = {} m; expected 0 <= epsilon < 1", p.epsilon));
  }
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

nlohmann::json ToJson(const std::vector<double>& v) { return nlohmann::json(v); }

}  // namespace

FieldPreset ParseFieldPreset(const std::string& text) {
  if (text == "auto") return FieldPreset::kAuto;
  if (text == "paper") return FieldPreset::kPaper;
  throw InputError(fmt::format("--preset '{}': expected 'auto' or 'paper'", text));
}

const char* ToString(FieldPreset preset) { return preset == FieldPreset::kAuto ? "auto" : "paper"; }

namespace internal {

FieldLevel LevelFromLibsvmModel(const svm_model& model, double sigma) {
  const int n = model.l;
  FieldLevel level;
  level.support_vectors.resize(3, n);
  level.coefficients.resize(n);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();  // libsvm stores sparse nodes: missing index = 0
    for (const svm_node* node = model.SV[i]; node->index != -1; ++node) {
      if (node->index >= 1 && node->index <= 3) p[node->index - 1] = node->value;
    }
    level.support_vectors.col(i) = p;
    level.coefficients[i] = model.sv_coef[0][i];
  }
  level.sigma = sigma;
  level.b = -model.rho[0];
  return level;
}

DistanceField FieldFromLibsvmModel(const svm_model& model, double sigma, const TrustedRegion& region) {
  return DistanceField(std::vector<FieldLevel>{LevelFromLibsvmModel(model, sigma)}, region);
}

struct LibsvmModel::Impl {
  std::vector<svm_node> nodes;
  std::vector<svm_node*> sv;
  std::vector<double> coef;
  double* coef_ptr = nullptr;
  double rho = 0.0;
  svm_model model{};
};

LibsvmModel::LibsvmModel(const DistanceField& field, std::size_t level_index) : impl_(new Impl) {
  if (level_index >= field.level_count()) {
    delete impl_;
    throw InputError(fmt::format("LibsvmModel: level {} of a field with {} levels", level_index, field.level_count()));
  }
  const FieldLevel& level = field.levels()[level_index];
  const auto n = static_cast<std::size_t>(level.coefficients.size());
  impl_->nodes.resize(4 * n);
  impl_->sv.resize(n);
  impl_->coef.assign(level.coefficients.data(), level.coefficients.data() + n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) {
      impl_->nodes[4 * i + static_cast<std::size_t>(c)] = {c + 1, level.support_vectors(c, static_cast<Eigen::Index>(i))};
    }
    impl_->nodes[4 * i + 3] = {-1, 0.0};
    impl_->sv[i] = &impl_->nodes[4 * i];
  }
  impl_->coef_ptr = impl_->coef.data();
  impl_->rho = -level.b;
  svm_model& m = impl_->model;
  m.param.svm_type = EPSILON_SVR;
  m.param.kernel_type = RBF;
  m.param.gamma = 1.0 / (2.0 * level.sigma * level.sigma);
  m.nr_class = 2;
  m.l = static_cast<int>(n);
  m.SV = impl_->sv.data();
  m.sv_coef = &impl_->coef_ptr;
  m.rho = &impl_->rho;
  m.free_sv = 0;
}

LibsvmModel::~LibsvmModel() { delete impl_; }

double LibsvmModel::Predict(const Eigen::Vector3d& x) const {
  const svm_node q[4] = {{1, x.x()}, {2, x.y()}, {3, x.z()}, {-1, 0.0}};
  return svm_predict(&impl_->model, q);
}

}  // namespace internal

namespace {

// One libsvm epsilon-SVR RBF fit of labels y at positions x (3 x S).
FieldLevel TrainLevel(const Eigen::Matrix3Xd& x, const Eigen::VectorXd& y, const SvrParameters& params,
                      double solver_tolerance, TrainCost* cost) {
  CheckParameters(params);
  if (!(std::isfinite(solver_tolerance) && solver_tolerance > 0.0)) {
    throw InputError(fmt::format("SVR: solver tolerance {}; expected > 0", solver_tolerance));
  }
  if (x.cols() != y.size() || x.cols() < 2) {
    throw InputError(fmt::format("SVR: {} samples and {} labels; expected equal counts >= 2", x.cols(), y.size()));
  }
  SilenceLibsvm();
  const FixedFloatingPointMode fp_mode;
  const auto n = static_cast<std::size_t>(x.cols());
  std::vector<svm_node> nodes(4 * n);
  std::vector<svm_node*> rows(n);
  std::vector<double> labels(y.data(), y.data() + n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) nodes[4 * i + static_cast<std::size_t>(c)] = {c + 1, x(c, static_cast<Eigen::Index>(i))};
    nodes[4 * i + 3] = {-1, 0.0};
    rows[i] = &nodes[4 * i];
  }
  svm_problem problem{};
  problem.l = static_cast<int>(n);
  problem.y = labels.data();
  problem.x = rows.data();
  svm_parameter param{};
  param.svm_type = EPSILON_SVR;
  param.kernel_type = RBF;
  param.degree = 3;
  param.gamma = 1.0 / (2.0 * params.sigma * params.sigma);
  param.coef0 = 0.0;
  param.cache_size = 200.0;  // [MB]
  param.eps = solver_tolerance;
  param.C = params.C;
  param.nr_weight = 0;
  param.nu = 0.5;
  param.p = params.epsilon;
  param.shrinking = 1;
  param.probability = 0;
  if (const char* error = svm_check_parameter(&problem, &param)) {
    throw InputError(fmt::format("SVR: libsvm rejected the parameters: {}", error));
  }
  libsvm_output.clear();
  svm_model* model = svm_train(&problem, &param);
  if (model == nullptr) throw Error("SVR: libsvm's svm_train returned no model");
  if (cost != nullptr) {
    cost->iterations = ParseIterations(libsvm_output);
    cost->work = static_cast<double>(cost->iterations) * static_cast<double>(n);
  }
  std::unique_ptr<svm_model, void (*)(svm_model*)> owner(model, [](svm_model* m) { svm_free_and_destroy_model(&m); });
  return internal::LevelFromLibsvmModel(*model, params.sigma);
}

}  // namespace

DistanceField TrainField(const TrainingSet& set, const SvrParameters& params, double solver_tolerance,
                         TrainCost* cost) {
  return DistanceField(std::vector<FieldLevel>{TrainLevel(set.x, set.y, params, solver_tolerance, cost)}, set.region);
}

namespace {
constexpr double kAllProbes[] = {-0.01, -0.005, 0.0, 0.005, 0.01};  // [m]
// Outside and on the surface only: a probe p + t n with t > 0 off a convex body is exactly t
// from it, while inside (t < 0) near a convex crease the other piece is nearer than |t|.
constexpr double kOutsideProbes[] = {0.0, 0.005, 0.01};  // [m]

template <std::size_t N>
ValidationError ValidateAt(const DistanceField& field, const TrainingSet& set, const double (&kProbes)[N]) {
  const FixedFloatingPointMode fp_mode;
  ValidationError v;
  double sum2 = 0.0;
  Eigen::Index ok = 0;
  std::vector<double> angles;
  angles.reserve(static_cast<std::size_t>(set.validation_points.cols()));
  for (Eigen::Index j = 0; j < set.validation_points.cols(); ++j) {
    const Eigen::Vector3d p = set.validation_points.col(j);
    const Eigen::Vector3d n = set.validation_normals.col(j);
    for (double t : kProbes) {
      const FieldSample s = field.Evaluate(p + t * n);
      const double e = s.gamma - t;
      sum2 += e * e;
      v.max_abs_m = std::max(v.max_abs_m, std::abs(e));
      ++v.probes;
      if (s.status == FieldStatus::kOk) ++ok;
      if (t == 0.0) {
        angles.push_back(std::acos(std::clamp(s.normal.dot(n), -1.0, 1.0)) * 180.0 / std::numbers::pi);
      }
    }
  }
  if (v.probes > 0) {
    v.rms_m = std::sqrt(sum2 / static_cast<double>(v.probes));
    v.trusted_fraction = static_cast<double>(ok) / static_cast<double>(v.probes);
  }
  v.normal_p95_deg = Percentile(angles, 0.95);
  double a2 = 0.0;
  for (double a : angles) a2 += a * a;
  if (!angles.empty()) v.normal_rms_deg = std::sqrt(a2 / static_cast<double>(angles.size()));
  return v;
}
}  // namespace

ValidationError Validate(const DistanceField& field, const TrainingSet& set) { return ValidateAt(field, set, kAllProbes); }

double ValidationScore(const ValidationError& v) {
  constexpr double kDistanceTarget = 0.001;  // [m] issue 4: RMS within 1 cm of the surface
  constexpr double kAngleTarget = 5.0;       // [deg] issue 4: normal p95
  return (v.rms_m / kDistanceTarget) * (v.rms_m / kDistanceTarget) +
         (v.normal_rms_deg / kAngleTarget) * (v.normal_rms_deg / kAngleTarget);
}

namespace {

// Cherkassky & Ma, "Practical selection of SVM parameters and noise estimation for SVM
// regression" (Neural Networks 17, 2004): C from the spread of the labels,
// C = max(|mean + 3 std|, |mean - 3 std|), and epsilon from the noise and the sample count,
// epsilon = 3 noise sqrt(ln n / n). auto searches multiples of both.
double LabelScaleC(const Eigen::VectorXd& y) {
  const double mean = y.mean();
  const double sd = std::sqrt(std::max(0.0, (y.array() - mean).square().mean()));
  return std::max(std::abs(mean + 3.0 * sd), std::abs(mean - 3.0 * sd));
}

double NoiseEpsilon(double noise, Eigen::Index samples) {
  const auto n = static_cast<double>(std::max<Eigen::Index>(samples, 3));
  return 3.0 * noise * std::sqrt(std::log(n) / n);
}

// One point of the auto grid: absolute sigma, multipliers of the data's C and epsilon.
struct GridPoint {
  double sigma = 0.1;
  double c_factor = 1.0;
  double epsilon_factor = 1.0;
  std::vector<double> offsets;
};

}  // namespace

namespace {

// The fine level (docs/method.md section 1, "Multi-scale field").
constexpr double kFineSigmaFractions[] = {1.0 / 2.0, 1.0 / 3.0, 1.0 / 5.0};  // of the coarse sigma, tried in order
constexpr double kCreaseCos = 0.7071067811865476;  // cos 45 deg: normals this far apart meet in a crease
constexpr double kCreaseReach = 1.5;               // crease band: within this many fine sigmas of a crease
constexpr double kFineCFactor = 3.0;               // C = 3 x the label-scale C of the residual
constexpr double kFineEpsilonFactor = 3.0;         // epsilon = 3 x the noise epsilon

struct FineChoice {
  bool chosen = false;
  std::optional<DistanceField> field;
  SvrParameters params;
  double work = 0.0;
  Eigen::Index crease_points = 0;
};

// Distance from each training surface point to the nearest training surface point whose
// normal is more than 45 deg from its own (infinity where there is none).
std::vector<double> CreaseDistances(const TrainingSet& set) {
  const Eigen::Index m = set.surface_normals.cols();
  std::vector<Eigen::Index> first(static_cast<std::size_t>(m), -1);  // the surface sample of each point
  for (Eigen::Index i = 0; i < set.x.cols(); ++i) {
    const Eigen::Index j = set.source[static_cast<std::size_t>(i)];
    if (j >= 0 && first[static_cast<std::size_t>(j)] < 0) first[static_cast<std::size_t>(j)] = i;
  }
  std::vector<double> distance(static_cast<std::size_t>(m), std::numeric_limits<double>::infinity());
  for (Eigen::Index j = 0; j < m; ++j) {
    const Eigen::Vector3d pj = set.x.col(first[static_cast<std::size_t>(j)]);
    for (Eigen::Index i = j + 1; i < m; ++i) {
      if (set.surface_normals.col(i).dot(set.surface_normals.col(j)) >= kCreaseCos) continue;
      const double d = (Eigen::Vector3d(set.x.col(first[static_cast<std::size_t>(i)])) - pj).norm();
      distance[static_cast<std::size_t>(i)] = std::min(distance[static_cast<std::size_t>(i)], d);
      distance[static_cast<std::size_t>(j)] = std::min(distance[static_cast<std::size_t>(j)], d);
    }
  }
  return distance;
}

// Fits the fine level to the coarse field's residual on the near-surface samples (the shell
// left out) of the points within kCreaseReach fine sigmas of a crease; every other near
// sample gets the target 0, inside the tube, so the level adds no support vector there and
// cannot fit the noise of the smooth parts. Tries each fine sigma (options.fine_sigma, or the
// coarse sigma times kFineSigmaFractions, at least the sample spacing) while the budget `left`
// allows, scores each two-level field on the held-out points (ValidationScore) and keeps the
// best if it beats the coarse field alone by kScoreMargin (always, when fine_sigma is fixed).
FineChoice FineLevel(const DistanceField& coarse, const TrainingSet& set, double coarse_sigma, const CloudScale& scale,
                     const FitOptions& options, double left, std::vector<FitCandidate>& candidates) {
  FineChoice choice;
  std::vector<double> sigmas;
  // Not narrower than the subsample's spacing (the voxel edge): between samples a narrower
  // kernel has nothing to fit.
  const double min_sigma = std::max(set.spacing, scale.spacing);
  if (options.fine_sigma) {
    sigmas = {*options.fine_sigma};
  } else {
    for (double f : kFineSigmaFractions) {
      if (coarse_sigma * f >= min_sigma) sigmas.push_back(coarse_sigma * f);
    }
  }
  spdlog::debug("fine level: {} sigmas from {} m (voxel {} m, spacing {} m)", sigmas.size(), min_sigma, set.spacing,
                scale.spacing);
  if (sigmas.empty() || set.surface_normals.cols() == 0) return choice;
  const std::vector<double> crease = CreaseDistances(set);
  const Eigen::Index near = set.x.cols() - set.shell_points;
  const Eigen::Matrix3Xd x = set.x.leftCols(near);
  Eigen::VectorXd residual(near);
  for (Eigen::Index i = 0; i < near; ++i) residual[i] = set.y[i] - coarse.EvaluateReference(x.col(i)).gamma;

  double best_score = ValidationScore(Validate(coarse, set));
  double worst = 0.0;
  for (double sigma : sigmas) {
    if (worst > 0.0 ? choice.work + worst > left : !(left > 0.0)) {
      spdlog::debug("fine level sigma {} skipped: over the work budget", sigma);
      continue;
    }
    Eigen::VectorXd target = Eigen::VectorXd::Zero(near);
    Eigen::Index band = 0;
    for (std::size_t j = 0; j < crease.size(); ++j) band += crease[j] < kCreaseReach * sigma;
    for (Eigen::Index i = 0; i < near; ++i) {
      const Eigen::Index j = set.source[static_cast<std::size_t>(i)];
      if (j >= 0 && crease[static_cast<std::size_t>(j)] < kCreaseReach * sigma) target[i] = residual[i];
    }
    const double c = kFineCFactor * LabelScaleC(target);
    if (!(c > 0.0)) continue;  // no crease: nothing for a fine level to do
    SvrParameters p;
    p.sigma = sigma;
    p.C = c;
    p.epsilon = std::clamp(kFineEpsilonFactor * NoiseEpsilon(scale.noise, near), kMinEpsilon,
                           std::max(kMinEpsilon, scale.noise));
    const auto t0 = std::chrono::steady_clock::now();
    TrainCost cost;
    FieldLevel level = TrainLevel(x, target, p, options.solver_tolerance, &cost);
    {
      // libsvm's b is set by the free support vectors in the crease band; away from it the
      // level is b alone, a constant shift of the whole field. Re-centre it so the level
      // averages 0 over the samples outside the band, where its target is 0.
      const DistanceField alone(std::vector<FieldLevel>{level}, set.region);
      double sum = 0.0;
      Eigen::Index count = 0;
      for (Eigen::Index i = 0; i < near; ++i) {
        const Eigen::Index j = set.source[static_cast<std::size_t>(i)];
        if (j >= 0 && crease[static_cast<std::size_t>(j)] < kCreaseReach * sigma) continue;
        sum += alone.EvaluateReference(x.col(i)).gamma;
        ++count;
      }
      if (count > 0) level.b -= sum / static_cast<double>(count);
    }
    FitCandidate cand;
    cand.level = 1;
    cand.fit_time_s = Seconds(t0);
    cand.iterations = cost.iterations;
    cand.work = cost.work;
    choice.work += cost.work;
    worst = std::max(worst, cost.work);
    cand.params = p;
    cand.surface_points = band;
    cand.training_samples = near;
    cand.support_vectors = level.coefficients.size();
    std::vector<FieldLevel> levels = coarse.levels();
    levels.push_back(std::move(level));
    DistanceField field(std::move(levels), set.region);
    cand.validation = Validate(field, set);
    cand.score = ValidationScore(cand.validation);
    spdlog::debug("fine level sigma {} C {:.3g} epsilon {:.3g}: {} crease points, {} SV, {} iterations, {:.2f} s, "
                  "validation RMS {:.3f} mm, normal RMS {:.2f} deg, score {:.3f} (coarse alone or best {:.3f})",
                  p.sigma, p.C, p.epsilon, band, cand.support_vectors, cand.iterations, cand.fit_time_s,
                  cand.validation.rms_m * 1e3, cand.validation.normal_rms_deg, cand.score, best_score);
    if (options.fine_sigma || cand.score < best_score * (1.0 - kScoreMargin)) {
      best_score = cand.score;
      choice.chosen = true;
      choice.field = std::move(field);
      choice.params = p;
      choice.crease_points = band;
    }
    candidates.push_back(std::move(cand));
  }
  return choice;
}

}  // namespace

namespace {

void CheckTimeBudget(const FitOptions& options) {
  if (!(std::isfinite(options.time_budget_s) && options.time_budget_s > 0.0)) {
    throw InputError(fmt::format("--time-budget {} s; expected a positive number", options.time_budget_s));
  }
}

// One piece: the whole fit as it was before pieced fields. `held_out` (optional) receives the
// final training set's held-out points and normals.
FieldFit FitOnePiece(const SurfaceCloud& cloud, const FitOptions& options, const std::string& what,
                     TrainingSet* held_out) {
  const auto start = std::chrono::steady_clock::now();
  const FixedFloatingPointMode fp_mode;
  CheckTimeBudget(options);
  if (options.max_points < 20) {
    throw InputError(fmt::format("--max-points {}; expected at least 20", options.max_points));
  }
  if (options.sigma) CheckParameters({*options.sigma, 1.0, 0.0});
  if (options.C) CheckParameters({1.0, *options.C, 0.0});
  if (options.epsilon) CheckParameters({1.0, 1.0, *options.epsilon});
  if (options.fine_sigma) {
    CheckParameters({*options.fine_sigma, 1.0, 0.0});
    if (options.preset != FieldPreset::kAuto || !options.fine_levels) {
      throw InputError("--fine-sigma: a fine level needs --preset auto (and no --single-level)");
    }
  }
  const SurfaceCloud surface = ValidatedSurface(cloud, what);
  const CloudScale scale = EstimateScale(surface, options.seed);

  TrainingOptions training;
  training.shell_heights = options.shell_heights.value_or(kDefaultShell);
  training.max_surface_points = options.max_points;
  training.max_validation_points = kValidationPoints;
  training.seed = options.seed;
  training.min_gradient_norm = options.min_gradient_norm;
  training.consistent_offset_labels = options.preset == FieldPreset::kAuto;

  FieldFit fit;
  fit.stats.scale = scale;
  fit.stats.input_points = cloud.size();
  fit.shell_heights = training.shell_heights;
  fit.stats.work_budget = options.time_budget_s * kReferenceWorkPerSecond;
  // auto keeps kFineShare of the budget for the fine level; the coarse search and final fit
  // plan with the rest (and whatever they leave over goes to the fine level too).
  const bool fine_stage = options.preset == FieldPreset::kAuto && options.fine_levels;
  const double coarse_budget = fit.stats.work_budget * (fine_stage ? 1.0 - kFineShare : 1.0);

  // The grid. paper: one point. auto (docs/method.md section 1): offsets from the noise;
  // sigma on a ladder between the sampling resolution and the data's extent; C and epsilon
  // as multiples of the label-scale C and the noise epsilon above (multiples, so that the
  // search subsample and the final fit, which differ in size, use the same rule).
  const std::vector<double> auto_offsets = {std::clamp(5.0 * scale.noise, 0.01, 0.03)};
  std::vector<double> sigmas;
  std::vector<double> c_factors = {3.0, 1.0, 10.0};
  std::vector<double> epsilon_factors = {3.0, 1.0};
  std::vector<std::vector<double>> offset_sets;
  if (options.preset == FieldPreset::kPaper) {
    sigmas = {0.2};
    offset_sets = {kPaperOffsets};
  } else {
    offset_sets = {auto_offsets};
    // The kernel must span several samples (4 spacings of the subsample at most points) and
    // no more than twice the data: 0.2 m / 1.6^k, k = 0..4 (0.2 m down to 3 cm). Not below:
    // on depth frames the held-out score, dominated by the rounded crease where a visible
    // wall meets the face, asks for narrower kernels that then fit the noise on the face
    // (mirror frame, seed 41: sigma 1.9 cm gave 0.82 mm RMS against the truth, 3.1 cm 0.48 mm).
    const double area = std::pow(0.5 * scale.extent, 2.0) * 2.0;  // footprint, from the diagonal
    const double subsample_spacing =
        std::max(scale.spacing, std::sqrt(area / static_cast<double>(std::max(1, options.max_points))));
    for (double s = 0.2; s > 0.025; s /= kSigmaStep) {
      if (s >= 4.0 * subsample_spacing && s <= 2.0 * scale.extent) sigmas.push_back(s);
    }
    if (sigmas.empty()) sigmas = {std::clamp(0.5 * scale.extent, 0.01, 0.2)};
  }
  if (options.sigma) sigmas = {*options.sigma};
  if (!options.offsets.empty()) offset_sets = {options.offsets};
  // Fixed values (paper preset or flags) replace the factors.
  const bool fixed_c = options.C.has_value() || options.preset == FieldPreset::kPaper;
  const bool fixed_epsilon = options.epsilon.has_value() || options.preset == FieldPreset::kPaper;
  if (fixed_c) c_factors = {1.0};
  if (fixed_epsilon) epsilon_factors = {1.0};
  const double paper_c = 100.0, paper_epsilon = 0.01;
  auto resolve = [&](const GridPoint& g, const TrainingSet& set) {
    SvrParameters p;
    p.sigma = g.sigma;
    p.C = options.C ? *options.C : fixed_c ? paper_c : g.c_factor * LabelScaleC(set.y);
    p.epsilon = options.epsilon ? *options.epsilon
                : fixed_epsilon ? paper_epsilon
                                : std::clamp(g.epsilon_factor * NoiseEpsilon(scale.noise, set.x.cols()), kMinEpsilon,
                                             std::max(kMinEpsilon, scale.noise));
    return p;
  };

  const bool search = sigmas.size() * c_factors.size() * epsilon_factors.size() * offset_sets.size() > 1;
  GridPoint best{sigmas.front(), c_factors.front(), epsilon_factors.front(), offset_sets.front()};
  double spent = 0.0;        // work so far
  double best_work = 0.0;    // work of the best candidate's search fit
  Eigen::Index search_points = 0;
  if (search) {
    // Search on a smaller subsample, then fit the winner on the full one. The budget is
    // deterministic work (solver iterations x samples): before each candidate the search
    // checks that the work spent, a candidate as costly as the costliest so far and the
    // final fit predicted from it (work ~ samples^2: iterations and the cost of each grow
    // with the sample count) still fit in it.
    TrainingOptions small = training;
    small.max_surface_points = std::min(options.max_points, kSearchPoints);
    double worst = 0.0;
    double growth = 1.0;
    double best_score = std::numeric_limits<double>::infinity();
    std::map<std::tuple<double, double, double, std::vector<double>>, bool> tried;
    auto try_candidate = [&](const GridPoint& g) {
      if (!tried.emplace(std::make_tuple(g.sigma, g.c_factor, g.epsilon_factor, g.offsets), true).second) return true;
      // libsvm's iterations grow about linearly with C (measured 6.7k, 17k and 49k at C = 0.1,
      // 0.3 and 1 on the analytic wave): a candidate with a larger C factor is predicted to cost
      // proportionally more than the costliest so far.
      // A candidate is tried only if, should it win, its own final fit at the full subsample
      // would still fit (a winner the budget cannot refit at full size is no win), and so
      // would the best so far's.
      const double predicted = worst * std::max(1.0, g.c_factor / c_factors.front());
      if (!fit.stats.candidates.empty() &&
          spent + predicted + std::max(predicted, best_work) * growth > coarse_budget) {
        spdlog::debug("fit candidate sigma {} C x{} epsilon x{} skipped: over the work budget", g.sigma, g.c_factor,
                      g.epsilon_factor);
        return true;  // skipped; a cheaper one later may still fit
      }
      TrainingOptions o = small;
      o.offsets = g.offsets;
      const TrainingSet set = BuildTrainingSet(surface, o);
      const SvrParameters p = resolve(g, set);
      const auto t0 = std::chrono::steady_clock::now();
      TrainCost cost;
      const DistanceField field = TrainField(set, p, options.solver_tolerance, &cost);
      FitCandidate c;
      c.fit_time_s = Seconds(t0);
      c.iterations = cost.iterations;
      c.work = cost.work;
      spent += cost.work;
      worst = std::max(worst, cost.work);
      c.params = p;
      c.offsets = g.offsets;
      c.surface_points = set.surface_points;
      c.training_samples = set.x.cols();
      c.support_vectors = field.size();
      c.validation = Validate(field, set);
      c.score = ValidationScore(c.validation);
      search_points = set.surface_points;
      {
        // Predicted size of the final set: surface points scale with max_points, the set with them.
        const double ratio = static_cast<double>(std::min<Eigen::Index>(options.max_points, surface.size())) /
                             static_cast<double>(std::max<Eigen::Index>(1, set.surface_points));
        growth = std::max(1.0, ratio * ratio);
      }
      if (c.score < best_score * (1.0 - kScoreMargin) || fit.stats.candidates.empty()) {
        best_score = c.score;
        best = g;
        best_work = cost.work;
      }
      spdlog::debug("fit candidate sigma {} C {:.3g} epsilon {:.3g} offset {}: {} samples, {} SV, {} iterations, "
                    "{:.2f} s, validation RMS {:.3f} mm, normal RMS {:.2f} deg, score {:.3f}",
                    p.sigma, p.C, p.epsilon, g.offsets.front(), c.training_samples, c.support_vectors, c.iterations,
                    c.fit_time_s, c.validation.rms_m * 1e3, c.validation.normal_rms_deg, c.score);
      fit.stats.candidates.push_back(std::move(c));
      return true;
    };
    // Coordinate search: sigma (with the first C and epsilon factors), then C, epsilon, offsets.
    bool more = true;
    for (double s : sigmas) {
      if (more) more = try_candidate({s, c_factors.front(), epsilon_factors.front(), offset_sets.front()});
    }
    // Refine sigma between the ladder's neighbours of the best (half a ladder step each way).
    if (sigmas.size() > 1) {
      const double lo = *std::min_element(sigmas.begin(), sigmas.end());
      const double hi = *std::max_element(sigmas.begin(), sigmas.end());
      const double centre = best.sigma;
      for (double f : {1.0 / std::sqrt(kSigmaStep), std::sqrt(kSigmaStep)}) {
        const double s = centre * f;
        if (more && s >= lo && s <= hi) more = try_candidate({s, c_factors.front(), epsilon_factors.front(), offset_sets.front()});
      }
    }
    for (std::size_t i = 1; i < c_factors.size() && more; ++i) {
      GridPoint g = best;
      g.c_factor = c_factors[i];
      more = try_candidate(g);
    }
    for (std::size_t i = 1; i < epsilon_factors.size() && more; ++i) {
      GridPoint g = best;
      g.epsilon_factor = epsilon_factors[i];
      more = try_candidate(g);
    }
    for (std::size_t i = 1; i < offset_sets.size() && more; ++i) {
      GridPoint g = best;
      g.offsets = offset_sets[i];
      more = try_candidate(g);
    }
    fit.stats.search_work = spent;
    // The final fit gets what the budget has left: its subsample shrinks (work ~ samples^2)
    // when the best candidate's search fit predicts an overrun; never below the search size.
    const double remaining = coarse_budget - spent;
    const double ratio = remaining > 0.0 && best_work > 0.0 ? std::sqrt(remaining / best_work) : 1.0;
    const auto affordable = static_cast<int>(static_cast<double>(search_points) * ratio);
    if (affordable < training.max_surface_points) {
      training.max_surface_points = std::max(static_cast<int>(search_points), affordable);
      spdlog::debug("final fit limited to {} surface points by the work budget", training.max_surface_points);
    }
  }

  training.offsets = best.offsets;
  const TrainingSet set = BuildTrainingSet(surface, training);
  const SvrParameters params = resolve(best, set);
  const auto t0 = std::chrono::steady_clock::now();
  TrainCost cost;
  fit.field = TrainField(set, params, options.solver_tolerance, &cost);
  fit.stats.fit_time_s = Seconds(t0);
  fit.stats.final_work = cost.work;
  fit.stats.final_iterations = cost.iterations;
  spdlog::debug("final fit: sigma {} C {:.3g} epsilon {:.3g}: {} samples, {} SV, {} iterations, {:.2f} s", params.sigma,
                params.C, params.epsilon, set.x.cols(), fit.field.size(), cost.iterations, fit.stats.fit_time_s);
  fit.stats.relabelled = set.relabelled;
  if (fine_stage) {
    // The fine level gets what the search and the final fit left of the budget (unbudgeted
    // when nothing was searched, like the coarse fit): FineLevel starts a fit only while the
    // work left covers the costliest fine fit so far (the first, while anything is left; a
    // fine fit costs about 1 % of a coarse one).
    const double left = search ? fit.stats.work_budget - spent - cost.work : std::numeric_limits<double>::infinity();
    const FineChoice fine = FineLevel(fit.field, set, params.sigma, scale, options, left, fit.stats.candidates);
    fit.stats.fine_work = fine.work;
    fit.stats.crease_points = fine.crease_points;
    if (fine.chosen) {
      fit.field = *fine.field;
      fit.fine_params.push_back(fine.params);
    }
  }
  fit.params = params;
  fit.offsets = best.offsets;
  fit.stats.surface_points = set.surface_points;
  fit.stats.shell_points = set.shell_points;
  fit.stats.training_samples = set.x.cols();
  fit.stats.support_vectors = fit.field.size();
  fit.stats.validation = Validate(fit.field, set);
  fit.stats.total_time_s = Seconds(start);
  if (held_out != nullptr) {
    held_out->validation_points = set.validation_points;
    held_out->validation_normals = set.validation_normals;
  }

  fit.options = {{"preset", ToString(options.preset)},
                 {"sigma_m", params.sigma},
                 {"C", params.C},
                 {"epsilon_m", params.epsilon},
                 {"offsets_m", ToJson(best.offsets)},
                 {"shell_heights_m", ToJson(fit.shell_heights)},
                 {"time_budget_s", options.time_budget_s},
                 {"work_budget", fit.stats.work_budget},
                 {"max_points", options.max_points},
                 {"seed", options.seed},
                 {"min_gradient_norm", options.min_gradient_norm},
                 {"solver_tolerance", options.solver_tolerance},
                 {"consistent_offset_labels", training.consistent_offset_labels},
                 {"fine_levels", options.preset == FieldPreset::kAuto && options.fine_levels},
                 {"fine_sigma_m", options.fine_sigma ? nlohmann::json(*options.fine_sigma) : nlohmann::json(nullptr)},
                 {"split_pieces", options.preset == FieldPreset::kAuto && options.split_pieces}};
  nlohmann::json levels = nlohmann::json::array();
  levels.push_back({{"sigma_m", params.sigma}, {"C", params.C}, {"epsilon_m", params.epsilon}});
  for (const SvrParameters& p : fit.fine_params) {
    levels.push_back({{"sigma_m", p.sigma}, {"C", p.C}, {"epsilon_m", p.epsilon}});
  }
  fit.options["levels"] = std::move(levels);
  return fit;
}

}  // namespace

namespace {

// The split of docs/method.md, "Pieced field". The rule is the accuracy test's and the
// workpieces': a wall is a surface steeper than 60 deg against the face.
constexpr double kFaceConeDeg = 60.0;  // [deg] a normal within this of the face direction is the face's
// A steep-normal point that lies on the face (a perceived normal bent near the crease, not a
// wall): more face than steep neighbours within kRelabelRadius, at least kRelabelMinNeighbours
// of them, and within kRelabelPlaneTolerance of their plane. The radius is about two point
// spacings of a depth frame (2.4-2.9 mm), the tolerance about twice its noise (1 mm).
constexpr double kRelabelRadius = 0.006;         // [m]
constexpr int kRelabelMinNeighbours = 5;
constexpr double kRelabelPlaneTolerance = 0.002;  // [m]
// Wall sides by the azimuth of their normals about the face direction: a new side after a gap
// of kSideGapDeg or once a side spans kSideSpanDeg (a block's sides are 90 deg apart; the
// perceived normals of one flat side spread over about +/-10 deg).
constexpr double kSideGapDeg = 20.0;
constexpr double kSideSpanDeg = 45.0;
// A side with fewer points is too small to fit its own SVR (held-out points, a sigma search):
// its points join the side it continues in azimuth, or go into no piece.
constexpr int kMinSidePoints = 30;
constexpr int kMinFacePoints = 100;
// The one-piece fit the split is compared with gets kOnePieceShare of the work budget; the
// pieces share what it leaves, each side kMinSideShare of that at least, the face the rest.
constexpr double kOnePieceShare = 0.5;
constexpr double kMinSideShare = 0.1;
// Convexity: a convex crease puts each piece's data on the inside (Gamma <= 0) of the other
// pieces. More than kConcaveFraction of a piece's points beyond kConvexTolerance (3 noise
// estimates, at least 1 mm) outside another piece's field, within its gate, means a concave
// crease, where the max is wrong: one piece is kept.
constexpr double kConcaveFraction = 0.25;
// [m] a side's gate reaches this far beyond its outermost points (about two point spacings of
// a depth frame), so that its edge points are inside it and not on its boundary, where the
// face's field, extrapolated down the wall, would answer for them.
constexpr double kGateMargin = 0.005;

double Deg(double rad) { return rad * 180.0 / std::numbers::pi; }

struct NormalSplit {
  std::vector<Eigen::Index> face;
  std::vector<std::vector<Eigen::Index>> sides;
  Eigen::Matrix3Xd normals;  // the surface's, relabelled points given their face neighbours' normal
  Eigen::Index relabelled = 0;
  Eigen::Index dropped = 0;
};

// Every point of `surface` goes to the face, a side or (a side too small) nowhere.
NormalSplit SplitByNormals(const SurfaceCloud& surface) {
  NormalSplit split;
  split.normals = surface.normals;
  const Eigen::Index n = surface.size();
  Eigen::Vector3d up = surface.normals.rowwise().sum();
  if (!(up.norm() > 0.0)) return split;
  up.normalize();
  const double cos_face = std::cos(kFaceConeDeg * std::numbers::pi / 180.0);
  std::vector<bool> is_face(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) is_face[static_cast<std::size_t>(i)] = surface.normals.col(i).dot(up) >= cos_face;
  std::vector<bool> to_face = is_face;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (is_face[static_cast<std::size_t>(i)]) continue;
    const Eigen::Vector3d p = surface.points.col(i);
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero(), normal_sum = Eigen::Vector3d::Zero();
    int face_neighbours = 0, steep_neighbours = 0;
    for (Eigen::Index j = 0; j < n; ++j) {
      if (j == i || (surface.points.col(j) - p).squaredNorm() > kRelabelRadius * kRelabelRadius) continue;
      if (is_face[static_cast<std::size_t>(j)]) {
        ++face_neighbours;
        centroid += surface.points.col(j);
        normal_sum += surface.normals.col(j);
      } else {
        ++steep_neighbours;
      }
    }
    if (face_neighbours < kRelabelMinNeighbours || face_neighbours <= steep_neighbours) continue;
    centroid /= face_neighbours;
    const Eigen::Vector3d plane_normal = normal_sum.normalized();
    if (std::abs(plane_normal.dot(p - centroid)) < kRelabelPlaneTolerance) {
      to_face[static_cast<std::size_t>(i)] = true;
      split.normals.col(i) = plane_normal;
      ++split.relabelled;
    }
  }
  const Eigen::Vector3d t1 = up.unitOrthogonal();
  const Eigen::Vector3d t2 = up.cross(t1);
  std::vector<std::pair<double, Eigen::Index>> azimuth;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (to_face[static_cast<std::size_t>(i)]) {
      split.face.push_back(i);
    } else {
      const Eigen::Vector3d m = split.normals.col(i);
      azimuth.emplace_back(Deg(std::atan2(m.dot(t2), m.dot(t1))), i);
    }
  }
  if (azimuth.empty()) return split;
  std::sort(azimuth.begin(), azimuth.end());
  // Start after the largest gap, so that no side is cut at +/-180 deg.
  std::size_t start = 0;
  double largest = -1.0;
  for (std::size_t k = 0; k < azimuth.size(); ++k) {
    const double gap = k == 0 ? azimuth[0].first + 360.0 - azimuth.back().first : azimuth[k].first - azimuth[k - 1].first;
    if (gap > largest) {
      largest = gap;
      start = k;
    }
  }
  // Groups in azimuth order, each with whether it continues the one before it (split off by
  // the span, not by a gap).
  std::vector<std::vector<Eigen::Index>> groups;
  std::vector<bool> continues;
  double first = 0.0, previous = 0.0;
  const auto wrap = [](double d) { return d < 0.0 ? d + 360.0 : d; };
  for (std::size_t k = 0; k < azimuth.size(); ++k) {
    const auto& [a, i] = azimuth[(start + k) % azimuth.size()];
    const bool gap = k > 0 && wrap(a - previous) > kSideGapDeg;
    if (k == 0 || gap || wrap(a - first) > kSideSpanDeg) {
      groups.emplace_back();
      continues.push_back(k > 0 && !gap);
      first = a;
    }
    groups.back().push_back(i);
    previous = a;
  }
  // A group too small to fit goes to the side it continues (or that continues it): the tail of
  // a curved wall cut by the span. Otherwise it goes into no piece.
  const auto big = [](const std::vector<Eigen::Index>& g) { return static_cast<int>(g.size()) >= kMinSidePoints; };
  for (std::size_t g = 0; g < groups.size(); ++g) {
    if (big(groups[g])) continue;
    std::size_t into = groups.size();
    if (continues[g] && g > 0 && big(groups[g - 1])) {
      into = g - 1;
    } else if (g + 1 < groups.size() && continues[g + 1] && big(groups[g + 1])) {
      into = g + 1;
    }
    if (into < groups.size()) {
      groups[into].insert(groups[into].end(), groups[g].begin(), groups[g].end());
    } else {
      split.dropped += static_cast<Eigen::Index>(groups[g].size());
    }
    groups[g].clear();
  }
  for (auto& g : groups) {
    if (!g.empty()) split.sides.push_back(std::move(g));
  }
  return split;
}

SurfaceCloud Subcloud(const SurfaceCloud& surface, const Eigen::Matrix3Xd& normals,
                      const std::vector<Eigen::Index>& indices) {
  SurfaceCloud c;
  const auto m = static_cast<Eigen::Index>(indices.size());
  c.points.resize(3, m);
  c.normals.resize(3, m);
  c.reliable.resize(indices.size(), 1);
  for (Eigen::Index k = 0; k < m; ++k) {
    const Eigen::Index i = indices[static_cast<std::size_t>(k)];
    c.points.col(k) = surface.points.col(i);
    c.normals.col(k) = normals.col(i);
    if (!surface.reliable.empty()) c.reliable[static_cast<std::size_t>(k)] = surface.reliable[static_cast<std::size_t>(i)];
  }
  c.width = static_cast<int>(m);
  c.height = 1;
  return c;
}

double Work(const FieldFit& fit) { return fit.stats.search_work + fit.stats.final_work + fit.stats.fine_work; }

PieceSummary Summary(const std::string& name, Eigen::Index points, const FieldFit& fit) {
  PieceSummary p;
  p.name = name;
  p.input_points = points;
  p.params = fit.params;
  p.levels = fit.field.level_count();
  p.support_vectors = fit.field.size();
  p.total_time_s = fit.stats.total_time_s;
  p.work = Work(fit);
  p.validation = fit.stats.validation;
  return p;
}

// `box` grown (along its own axes) to hold `points`.
TrustedRegion Enclosing(TrustedRegion box, const Eigen::Matrix3Xd& points) {
  Eigen::Vector3d lo = -box.half_extent, hi = box.half_extent;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d local = box.R_base_box.transpose() * (points.col(i) - box.center);
    lo = lo.cwiseMin(local);
    hi = hi.cwiseMax(local);
  }
  box.center += box.R_base_box * (0.5 * (lo + hi));
  box.half_extent = 0.5 * (hi - lo) + Eigen::Vector3d::Constant(kGateMargin);
  return box;
}

// Fraction of `points` inside `gate` where `field` is above kConvexTolerance.
double OutsideFraction(const DistanceField& field, const Eigen::Matrix3Xd& points, double tolerance) {
  Eigen::Index inside = 0, outside = 0;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    if (!field.InDomain(points.col(i))) continue;
    ++inside;
    outside += field.Gamma(points.col(i)) > tolerance;
  }
  return inside == 0 ? 0.0 : static_cast<double>(outside) / static_cast<double>(inside);
}

}  // namespace

void ValidateFitOptions(const FitOptions& options) {
  CheckTimeBudget(options);
  if (options.max_points < 20) {
    throw InputError(fmt::format("--max-points {}; expected at least 20", options.max_points));
  }
  const auto positive_below = [](const char* option, double value, double limit, const char* unit) {
    if (!(std::isfinite(value) && value > 0.0 && value < limit)) {
      throw InputError(fmt::format("{} {}{}; expected 0 < {} < {}", option, value, unit, option + 2, limit));
    }
  };
  if (options.sigma) positive_below("--sigma", *options.sigma, 10.0, " m");
  if (options.fine_sigma) positive_below("--fine-sigma", *options.fine_sigma, 10.0, " m");
  if (options.C && !(std::isfinite(*options.C) && *options.C > 0.0)) {
    throw InputError(fmt::format("--C {}; expected C > 0", *options.C));
  }
  if (options.epsilon && !(std::isfinite(*options.epsilon) && *options.epsilon >= 0.0 && *options.epsilon < 1.0)) {
    throw InputError(fmt::format("--epsilon {} m; expected 0 <= epsilon < 1", *options.epsilon));
  }
  for (double d : options.offsets) positive_below("--offset", d, 1.0, " m");
  if (options.shell_heights) {
    for (double h : *options.shell_heights) positive_below("--shell", h, 1.0, " m");
  }
  if (!(std::isfinite(options.min_gradient_norm) && options.min_gradient_norm >= 0.0)) {
    throw InputError(fmt::format("--min-gradient-norm {}; expected a number >= 0", options.min_gradient_norm));
  }
  if (!(std::isfinite(options.solver_tolerance) && options.solver_tolerance > 0.0)) {
    throw InputError(fmt::format("solver tolerance {}; expected > 0", options.solver_tolerance));
  }
  if (options.fine_sigma && (options.preset != FieldPreset::kAuto || !options.fine_levels)) {
    throw InputError("--fine-sigma: a fine level needs --preset auto (and no --single-level)");
  }
}

FieldFit FitDistanceField(const SurfaceCloud& cloud, const FitOptions& options, const std::string& what) {
  ValidateFitOptions(options);
  if (options.preset != FieldPreset::kAuto || !options.split_pieces) return FitOnePiece(cloud, options, what, nullptr);
  const auto start = std::chrono::steady_clock::now();
  CheckTimeBudget(options);
  const SurfaceCloud surface = ValidatedSurface(cloud, what);
  const double work_budget = options.time_budget_s * kReferenceWorkPerSecond;
  const NormalSplit split = SplitByNormals(surface);
  const bool splittable =
      static_cast<int>(split.face.size()) >= kMinFacePoints &&
      std::any_of(split.sides.begin(), split.sides.end(),
                  [](const std::vector<Eigen::Index>& side) { return static_cast<int>(side.size()) >= kMinSidePoints; });

  // The one-piece fit the split is compared with, on its held-out points, with kOnePieceShare
  // of the budget (all of it when there is no wall side to split off); the pieces get the rest.
  FitOptions one = options;
  one.split_pieces = false;
  one.time_budget_s = options.time_budget_s * (splittable ? kOnePieceShare : 1.0);
  TrainingSet held_out;
  FieldFit single = FitOnePiece(cloud, one, what, &held_out);
  single.options["split_pieces"] = true;
  single.options["time_budget_s"] = options.time_budget_s;
  single.options["work_budget"] = work_budget;
  single.stats.work_budget = work_budget;
  single.pieces.push_back(Summary("one piece", surface.size(), single));
  double left = work_budget - Work(single);
  auto finish_single = [&](const std::string& outcome) {
    single.stats.split_outcome = outcome;
    single.stats.total_time_s = Seconds(start);
    return single;
  };

  // The surface points at each position (the held-out points are copies of some of them).
  std::map<std::tuple<double, double, double>, std::vector<Eigen::Index>> at_position;
  for (Eigen::Index i = 0; i < surface.size(); ++i) {
    const Eigen::Vector3d p = surface.points.col(i);
    at_position[std::make_tuple(p.x(), p.y(), p.z())].push_back(i);
  }
  auto surface_points_at = [&](const Eigen::Vector3d& p) -> const std::vector<Eigen::Index>* {
    const auto it = at_position.find(std::make_tuple(p.x(), p.y(), p.z()));
    return it == at_position.end() ? nullptr : &it->second;
  };
  // Held-out points of the one-piece fit are left out of every piece, so both are judged on
  // points neither trained on.
  std::vector<bool> excluded(static_cast<std::size_t>(surface.size()), false);
  for (Eigen::Index j = 0; j < held_out.validation_points.cols(); ++j) {
    if (const auto* same = surface_points_at(held_out.validation_points.col(j))) {
      for (Eigen::Index i : *same) excluded[static_cast<std::size_t>(i)] = true;
    }
  }
  // A piece trains on its points that are not held out; a side's gate covers all of its points.
  auto training = [&](const std::vector<Eigen::Index>& indices) {
    std::vector<Eigen::Index> kept;
    for (Eigen::Index i : indices) {
      if (!excluded[static_cast<std::size_t>(i)]) kept.push_back(i);
    }
    return kept;
  };
  std::vector<std::vector<Eigen::Index>> side_training;
  std::vector<std::size_t> side_of;  // the split.sides entry each side_training came from
  for (std::size_t s = 0; s < split.sides.size(); ++s) {
    std::vector<Eigen::Index> kept = training(split.sides[s]);
    if (static_cast<int>(kept.size()) < kMinSidePoints) continue;
    side_training.push_back(std::move(kept));
    side_of.push_back(s);
  }
  const std::vector<Eigen::Index> face_training = training(split.face);
  single.stats.split_relabelled = split.relabelled;
  single.stats.split_dropped = split.dropped;
  // Both fields are judged on the held-out points with the split's normals: a steep perceived
  // normal on the face's plane is a crease artefact, and probing along it would score the
  // rounded one-piece crease as the better fit.
  TrainingSet judged = held_out;
  for (Eigen::Index j = 0; j < judged.validation_points.cols(); ++j) {
    if (const auto* same = surface_points_at(judged.validation_points.col(j))) {
      judged.validation_normals.col(j) = split.normals.col(same->front());
    }
  }
  single.stats.one_piece_validation = ValidateAt(single.field, judged, kOutsideProbes);
  if (side_training.empty() || static_cast<int>(face_training.size()) < kMinFacePoints) {
    return finish_single("no wall side");
  }

  FitOptions piece_options = options;
  piece_options.split_pieces = false;
  Eigen::Index piece_points = static_cast<Eigen::Index>(face_training.size());
  for (const auto& side : side_training) piece_points += static_cast<Eigen::Index>(side.size());
  // Sides first (small), each with its share of what is left; the face gets the rest.
  std::vector<SurfaceCloud> side_clouds;
  std::vector<FieldFit> side_fits;
  std::vector<PieceSummary> summaries;
  const double pieces_work = std::max(0.0, left);
  for (std::size_t k = 0; k < side_training.size(); ++k) {
    const double share = std::max(kMinSideShare, static_cast<double>(side_training[k].size()) / static_cast<double>(piece_points));
    piece_options.time_budget_s = std::max(1e-3, share * pieces_work / kReferenceWorkPerSecond);
    const std::string name = fmt::format("side {}", k + 1);
    side_clouds.push_back(Subcloud(surface, split.normals, side_training[k]));
    side_fits.push_back(FitOnePiece(side_clouds.back(), piece_options, what + " (" + name + ")", nullptr));
    summaries.push_back(Summary(name, static_cast<Eigen::Index>(side_training[k].size()), side_fits.back()));
    left -= Work(side_fits.back());
  }
  piece_options.time_budget_s = std::max(1e-3, left / kReferenceWorkPerSecond);
  const SurfaceCloud face_cloud = Subcloud(surface, split.normals, face_training);
  FieldFit face = FitOnePiece(face_cloud, piece_options, what + " (face)", nullptr);
  summaries.insert(summaries.begin(), Summary("face", static_cast<Eigen::Index>(face_training.size()), face));
  for (PieceSummary& p : summaries) single.pieces.push_back(p);

  // Convex creases only (see kConcaveFraction).
  const double tolerance = std::max(0.001, 3.0 * single.stats.scale.noise);
  for (std::size_t k = 0; k < side_fits.size(); ++k) {
    if (OutsideFraction(side_fits[k].field, face_cloud.points, tolerance) > kConcaveFraction ||
        OutsideFraction(face.field, side_clouds[k].points, tolerance) > kConcaveFraction) {
      spdlog::debug("split: side {} meets the face in a concave crease; one piece", k + 1);
      return finish_single("concave crease");
    }
  }

  std::vector<FieldPiece> gated;
  for (std::size_t k = 0; k < side_fits.size(); ++k) {
    // The side's trusted box, grown to hold its held-out points too: they are the side's
    // data, and outside the gate the face's field would answer for them.
    gated.push_back({side_fits[k].field.levels(),
                     Enclosing(side_fits[k].field.trusted_region(),
                               Subcloud(surface, split.normals, split.sides[side_of[k]]).points)});
  }
  DistanceField pieced(face.field.levels(), face.field.trusted_region(), std::move(gated));
  const ValidationError pieced_validation = ValidateAt(pieced, judged, kOutsideProbes);
  single.stats.pieced_validation = pieced_validation;
  spdlog::debug("split: {} face points, {} sides; held-out one piece RMS {:.3f} mm, normal p95 {:.2f} deg; pieced "
                "RMS {:.3f} mm, normal p95 {:.2f} deg",
                face_training.size(), side_training.size(), single.stats.one_piece_validation.rms_m * 1e3,
                single.stats.one_piece_validation.normal_p95_deg, pieced_validation.rms_m * 1e3,
                pieced_validation.normal_p95_deg);
  // Kept when its normals are better by issue 4's own statistic, the p95, and its distances no
  // worse (both by kScoreMargin). Not by ValidationScore: its mean square of the angle is
  // dominated by the held-out points near a crease whose perceived normals are bent (tens of
  // degrees, below the wall cone, so not relabelled), which the one-piece field's rounded
  // crease follows and the pieces' sharp one does not (dev seed 141, mirror: normal RMS 10.3
  // against 10.9 deg, p95 28.4 against 4.2 deg).
  const ValidationError& one_v = single.stats.one_piece_validation;
  if (!(pieced_validation.rms_m <= one_v.rms_m * (1.0 + kScoreMargin) &&
        pieced_validation.normal_p95_deg < one_v.normal_p95_deg * (1.0 - kScoreMargin))) {
    return finish_single("validation prefers one piece");
  }

  FieldFit fit = std::move(face);
  fit.field = std::move(pieced);
  fit.pieces = std::move(single.pieces);
  fit.stats.split_outcome = "kept";
  fit.stats.one_piece_validation = single.stats.one_piece_validation;
  fit.stats.pieced_validation = pieced_validation;
  fit.stats.validation = pieced_validation;
  fit.stats.split_relabelled = split.relabelled;
  fit.stats.split_dropped = split.dropped;
  fit.stats.input_points = cloud.size();
  fit.stats.support_vectors = fit.field.size();
  fit.stats.work_budget = work_budget;
  fit.stats.total_time_s = Seconds(start);
  fit.options["time_budget_s"] = options.time_budget_s;
  fit.options["work_budget"] = work_budget;
  fit.options["split_pieces"] = true;
  return fit;
}

}  // namespace glide
