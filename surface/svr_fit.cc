// epsilon-SVR fit of the distance field through libsvm's C API (docs/method.md section 1).

#include "surface/svr_fit.h"

#include <libsvm/svm.h>

#include <algorithm>
#include <ctime>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <numbers>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "io/error.h"

namespace glide {
namespace {

// The time budget counts this thread's CPU time, not wall time: on a shared machine the
// wall time of a fit varies several-fold with the load, and the chosen model must not.
struct Clock {
  using time_point = double;
  static double now() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  }
};

double Seconds(double since) { return Clock::now() - since; }

void SilentPrint(const char*) {}

void SilenceLibsvm() {
  static std::once_flag once;
  std::call_once(once, [] { svm_set_print_string_function(&SilentPrint); });
}

// The paper gives no offsets; with its epsilon = 1 cm every label of an offset below
// 1 cm lies inside the tube (no support vectors, a constant field), so the paper preset
// uses +/-2 cm and +/-5 cm (docs/method.md section 1).
const std::vector<double> kPaperOffsets = {0.02, 0.05};
const std::vector<double> kDefaultShell = {0.03, 0.06, 0.10};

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

DistanceField FieldFromLibsvmModel(const svm_model& model, double sigma, const TrustedRegion& region) {
  const int n = model.l;
  Eigen::Matrix3Xd sv(3, n);
  Eigen::VectorXd coef(n);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();  // libsvm stores sparse nodes: missing index = 0
    for (const svm_node* node = model.SV[i]; node->index != -1; ++node) {
      if (node->index >= 1 && node->index <= 3) p[node->index - 1] = node->value;
    }
    sv.col(i) = p;
    coef[i] = model.sv_coef[0][i];
  }
  return DistanceField(std::move(sv), std::move(coef), sigma, -model.rho[0], region);
}

struct LibsvmModel::Impl {
  std::vector<svm_node> nodes;
  std::vector<svm_node*> sv;
  std::vector<double> coef;
  double* coef_ptr = nullptr;
  double rho = 0.0;
  svm_model model{};
};

LibsvmModel::LibsvmModel(const DistanceField& field) : impl_(new Impl) {
  const auto n = static_cast<std::size_t>(field.size());
  impl_->nodes.resize(4 * n);
  impl_->sv.resize(n);
  impl_->coef.assign(field.coefficients().data(), field.coefficients().data() + n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) {
      impl_->nodes[4 * i + static_cast<std::size_t>(c)] = {c + 1, field.support_vectors()(c, static_cast<Eigen::Index>(i))};
    }
    impl_->nodes[4 * i + 3] = {-1, 0.0};
    impl_->sv[i] = &impl_->nodes[4 * i];
  }
  impl_->coef_ptr = impl_->coef.data();
  impl_->rho = -field.b();
  svm_model& m = impl_->model;
  m.param.svm_type = EPSILON_SVR;
  m.param.kernel_type = RBF;
  m.param.gamma = field.lambda();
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

DistanceField TrainField(const TrainingSet& set, const SvrParameters& params, double solver_tolerance) {
  CheckParameters(params);
  if (!(std::isfinite(solver_tolerance) && solver_tolerance > 0.0)) {
    throw InputError(fmt::format("SVR: solver tolerance {}; expected > 0", solver_tolerance));
  }
  if (set.x.cols() != set.y.size() || set.x.cols() < 2) {
    throw InputError(fmt::format("SVR: {} samples and {} labels; expected equal counts >= 2", set.x.cols(),
                                 set.y.size()));
  }
  SilenceLibsvm();
  const auto n = static_cast<std::size_t>(set.x.cols());
  std::vector<svm_node> nodes(4 * n);
  std::vector<svm_node*> rows(n);
  std::vector<double> labels(set.y.data(), set.y.data() + n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) nodes[4 * i + static_cast<std::size_t>(c)] = {c + 1, set.x(c, static_cast<Eigen::Index>(i))};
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
  svm_model* model = svm_train(&problem, &param);
  if (model == nullptr) throw Error("SVR: libsvm's svm_train returned no model");
  std::unique_ptr<svm_model, void (*)(svm_model*)> owner(model, [](svm_model* m) { svm_free_and_destroy_model(&m); });
  return internal::FieldFromLibsvmModel(*model, params.sigma, set.region);
}

ValidationError Validate(const DistanceField& field, const TrainingSet& set) {
  ValidationError v;
  static constexpr double kProbes[] = {-0.01, -0.005, 0.0, 0.005, 0.01};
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
  return v;
}

FieldFit FitDistanceField(const SurfaceCloud& cloud, const FitOptions& options, const std::string& what) {
  const auto start = Clock::now();
  if (!(std::isfinite(options.time_budget_s) && options.time_budget_s > 0.0)) {
    throw InputError(fmt::format("--time-budget {} s; expected a positive number", options.time_budget_s));
  }
  if (options.max_points < 20) {
    throw InputError(fmt::format("--max-points {}; expected at least 20", options.max_points));
  }
  const SurfaceCloud surface = ValidatedSurface(cloud, what);
  const CloudScale scale = EstimateScale(surface, options.seed);

  TrainingOptions training;
  training.shell_heights = options.shell_heights.value_or(kDefaultShell);
  training.max_surface_points = options.max_points;
  training.seed = options.seed;
  training.min_gradient_norm = options.min_gradient_norm;

  // Candidate grids (each overridable by a single value).
  std::vector<double> sigmas, cs, epsilons;
  std::vector<std::vector<double>> offset_sets;
  if (options.preset == FieldPreset::kPaper) {
    sigmas = {0.2};
    cs = {100.0};
    epsilons = {0.01};
    offset_sets = {kPaperOffsets};
  } else {
    // Guidance measured in docs/method.md: epsilon about the noise (never below 1 mm: the
    // fit gets slow and no better), sigma 0.05-0.2 m, C 10-100, offsets about 1 cm.
    // The tube epsilon is free deviation: the flattest function inside it cuts curved
    // surfaces short by up to epsilon, so it stays near the noise; C = 10 first (C = 100
    // costs 3-10x the fit time for a small gain, measured on the analytic test shapes).
    const double noise = scale.noise;
    epsilons = {std::clamp(2.0 * noise, 0.001, 0.005), std::clamp(noise, 0.001, 0.005)};
    if (epsilons[1] == epsilons[0]) epsilons.pop_back();
    offset_sets = {{std::clamp(5.0 * noise, 0.01, 0.03)}};
    for (double s : {0.1, 0.05, 0.2}) {
      if (s <= 2.0 * scale.extent) sigmas.push_back(s);
    }
    if (sigmas.empty()) sigmas = {std::max(0.01, 0.5 * scale.extent)};
    cs = {10.0, 100.0};
  }
  if (options.sigma) sigmas = {*options.sigma};
  if (options.C) cs = {*options.C};
  if (options.epsilon) epsilons = {*options.epsilon};
  if (!options.offsets.empty()) offset_sets = {options.offsets};
  for (double s : sigmas) CheckParameters({s, cs.front(), epsilons.front()});
  for (double c : cs) CheckParameters({sigmas.front(), c, epsilons.front()});
  for (double e : epsilons) CheckParameters({sigmas.front(), cs.front(), e});

  FieldFit fit;
  fit.stats.scale = scale;
  fit.stats.input_points = cloud.size();
  fit.shell_heights = training.shell_heights;

  const bool search = sigmas.size() * cs.size() * epsilons.size() * offset_sets.size() > 1;
  SvrParameters best{sigmas.front(), cs.front(), epsilons.front()};
  std::vector<double> best_offsets = offset_sets.front();
  if (search) {
    // Search on a smaller subsample, then fit the winner on the full one. libsvm's time
    // grows faster than linearly in the sample count, so the final fit is predicted from
    // the search fits (exponent 1.7, measured between 1.3 and 2) and the search stops
    // early when it would not leave room for it.
    TrainingOptions small = training;
    small.max_surface_points = std::min(options.max_points, 400);
    const TrainingSet probe_set = [&] {
      TrainingOptions o = small;
      o.offsets = offset_sets.front();
      return BuildTrainingSet(surface, o);
    }();
    const TrainingSet full_probe = [&] {
      TrainingOptions o = training;
      o.offsets = offset_sets.front();
      return BuildTrainingSet(surface, o);
    }();
    const double growth = std::pow(static_cast<double>(full_probe.x.cols()) / static_cast<double>(probe_set.x.cols()), 1.7);
    double best_score = std::numeric_limits<double>::infinity();
    double worst_fit = 0.0;
    auto try_candidate = [&](const SvrParameters& p, const std::vector<double>& offsets) {
      if (!fit.stats.candidates.empty() && Seconds(start) + worst_fit * (1.0 + growth) > options.time_budget_s) {
        return false;
      }
      TrainingOptions o = small;
      o.offsets = offsets;
      const TrainingSet set = BuildTrainingSet(surface, o);
      const auto t0 = Clock::now();
      const DistanceField field = TrainField(set, p, options.solver_tolerance);
      FitCandidate c;
      c.fit_time_s = Seconds(t0);
      worst_fit = std::max(worst_fit, c.fit_time_s);
      c.params = p;
      c.offsets = offsets;
      c.surface_points = set.surface_points;
      c.training_samples = set.x.cols();
      c.support_vectors = field.size();
      c.validation = Validate(field, set);
      const double score = c.validation.rms_m;
      if (score < best_score) {
        best_score = score;
        best = p;
        best_offsets = offsets;
      }
      spdlog::debug("fit candidate sigma {} C {} epsilon {} offset {}: {} samples, {} SV, {:.2f} s, validation RMS {:.3f} mm",
                    p.sigma, p.C, p.epsilon, offsets.front(), c.training_samples, c.support_vectors, c.fit_time_s,
                    c.validation.rms_m * 1e3);
      fit.stats.candidates.push_back(std::move(c));
      return true;
    };
    // Coordinate search: sigma first (with the first C, epsilon, offsets), then C, epsilon, offsets.
    bool more = true;
    for (double s : sigmas) {
      if (more) more = try_candidate({s, cs.front(), epsilons.front()}, offset_sets.front());
    }
    const SvrParameters after_sigma = best;
    for (std::size_t i = 1; i < epsilons.size() && more; ++i) more = try_candidate({after_sigma.sigma, after_sigma.C, epsilons[i]}, best_offsets);
    const SvrParameters after_eps_step = best;
    for (std::size_t i = 1; i < cs.size() && more; ++i) more = try_candidate({after_eps_step.sigma, cs[i], after_eps_step.epsilon}, best_offsets);
    const SvrParameters after_eps = best;
    for (std::size_t i = 1; i < offset_sets.size() && more; ++i) more = try_candidate(after_eps, offset_sets[i]);
  }

  training.offsets = best_offsets;
  if (search && !fit.stats.candidates.empty()) {
    // Bound the final fit by what is left of the budget: shrink its surface subsample when
    // the search fits predict (time ~ samples^1.7) that the full one would overrun.
    const FitCandidate& last = fit.stats.candidates.back();
    double slowest = 0.0;
    for (const FitCandidate& c : fit.stats.candidates) {
      if (c.params.sigma == best.sigma && c.params.C == best.C && c.params.epsilon == best.epsilon) slowest = c.fit_time_s;
    }
    if (slowest <= 0.0) slowest = last.fit_time_s;
    const double remaining = std::max(0.05 * options.time_budget_s, options.time_budget_s - Seconds(start));
    const double ratio = std::pow(remaining / std::max(1e-6, slowest), 1.0 / 1.7);
    const auto affordable = static_cast<int>(static_cast<double>(last.surface_points) * ratio);
    if (affordable < training.max_surface_points) {
      training.max_surface_points = std::max(static_cast<int>(last.surface_points), affordable);
      spdlog::debug("final fit limited to {} surface points by the time budget", training.max_surface_points);
    }
  }
  const TrainingSet set = BuildTrainingSet(surface, training);
  const auto t0 = Clock::now();
  fit.field = TrainField(set, best, options.solver_tolerance);
  fit.stats.fit_time_s = Seconds(t0);
  spdlog::debug("final fit: {} samples, {} SV, {:.2f} s", set.x.cols(), fit.field.size(), fit.stats.fit_time_s);
  fit.params = best;
  fit.offsets = best_offsets;
  fit.stats.surface_points = set.surface_points;
  fit.stats.shell_points = set.shell_points;
  fit.stats.training_samples = set.x.cols();
  fit.stats.support_vectors = fit.field.size();
  fit.stats.validation = Validate(fit.field, set);
  fit.stats.total_time_s = Seconds(start);

  fit.options = {{"preset", ToString(options.preset)},
                 {"sigma_m", best.sigma},
                 {"C", best.C},
                 {"epsilon_m", best.epsilon},
                 {"offsets_m", ToJson(best_offsets)},
                 {"shell_heights_m", ToJson(fit.shell_heights)},
                 {"time_budget_s", options.time_budget_s},
                 {"max_points", options.max_points},
                 {"seed", options.seed},
                 {"min_gradient_norm", options.min_gradient_norm},
                 {"solver_tolerance", options.solver_tolerance}};
  return fit;
}

}  // namespace glide
