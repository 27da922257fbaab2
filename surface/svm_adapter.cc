// epsilon-SVR fits through libsvm's C API (docs/method.md section 1).

#include "surface/svm_adapter.h"

#include <fmt/format.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "io/error.h"
#include "surface/svm_adapter_internal.h"

#if defined(__SSE2__)
#include <pmmintrin.h>
#include <xmmintrin.h>
#define GLIDE_SVR_HAVE_MXCSR 1
#endif

namespace glide {
namespace {

// libsvm reports through one global print function, a plain pointer that every svm_train
// reads; glide parses the solver's iteration count out of what it prints ("optimization
// finished, #iter = N"), captured per thread. The pointer is set once per process, before the
// first fit, and never while fits may run: setting it on every fit, as fits on other threads
// read it, would be a data race (one ThreadSanitizer cannot see: both accesses are inside
// libsvm, which is not instrumented).
thread_local std::string libsvm_output;

// Keeps the tail of the output: the iteration count comes last, after one '.' per 1000
// iterations.
void CapturePrint(const char* text) {
  libsvm_output += text;
  if (libsvm_output.size() > 8192) libsvm_output.erase(0, libsvm_output.size() - 4096);
}

void RouteLibsvmOutputOnce() {
  static const bool routed = (internal::RouteLibsvmOutput(), true);  // thread-safe: a static's initialisation
  (void)routed;
}

// -1 when the output holds no iteration count.
long long ParseIterations(const std::string& text) {
  static constexpr const char* kKey = "#iter = ";
  const auto at = text.rfind(kKey);
  if (at == std::string::npos) return -1;
  return std::strtoll(text.c_str() + at + std::strlen(kKey), nullptr, 10);
}

void CheckParameters(const SvrParameters& p) {
  if (!(std::isfinite(p.sigma) && p.sigma > 0.0 && p.sigma < 10.0)) {
    throw InputError(fmt::format("SVR: sigma = {} m; expected 0 < sigma < 10", p.sigma));
  }
  if (!(std::isfinite(p.C) && p.C > 0.0)) throw InputError(fmt::format("SVR: C = {}; expected C > 0", p.C));
  if (!(std::isfinite(p.epsilon) && p.epsilon >= 0.0 && p.epsilon < 1.0)) {
    throw InputError(fmt::format("SVR: epsilon = {} m; expected 0 <= epsilon < 1", p.epsilon));
  }
}

// libsvm's sparse rows of the 3 x S positions x: nodes (index 1..3, then -1) and one row
// pointer into them per sample.
struct SparseRows {
  std::vector<svm_node> nodes;
  std::vector<svm_node*> rows;
};

SparseRows ToSparseRows(const Eigen::Matrix3Xd& x) {
  const auto n = static_cast<std::size_t>(x.cols());
  SparseRows s;
  s.nodes.resize(4 * n);
  s.rows.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c)
      s.nodes[4 * i + static_cast<std::size_t>(c)] = {c + 1, x(c, static_cast<Eigen::Index>(i))};
    s.nodes[4 * i + 3] = {-1, 0.0};
    s.rows[i] = &s.nodes[4 * i];
  }
  return s;
}

svm_parameter EpsilonSvrParameters(const SvrParameters& params, double solver_tolerance) {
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
  return param;
}

}  // namespace

namespace internal {

void RouteLibsvmOutput() { svm_set_print_string_function(&CapturePrint); }

FixedFloatingPointMode::FixedFloatingPointMode() noexcept {
#ifdef GLIDE_SVR_HAVE_MXCSR
  saved_ = _mm_getcsr();
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
  _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
#endif
}

FixedFloatingPointMode::~FixedFloatingPointMode() {
#ifdef GLIDE_SVR_HAVE_MXCSR
  _mm_setcsr(saved_);
#endif
}

double SecondsSince(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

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

FieldLevel TrainLevel(const Eigen::Matrix3Xd& x, const Eigen::VectorXd& y, const SvrParameters& params,
                      double solver_tolerance, TrainCost* cost) {
  CheckParameters(params);
  if (!(std::isfinite(solver_tolerance) && solver_tolerance > 0.0)) {
    throw InputError(fmt::format("SVR: solver tolerance {}; expected > 0", solver_tolerance));
  }
  if (x.cols() != y.size() || x.cols() < 2) {
    throw InputError(fmt::format("SVR: {} samples and {} labels; expected equal counts >= 2", x.cols(), y.size()));
  }
  RouteLibsvmOutputOnce();
  const FixedFloatingPointMode fp_mode;
  const auto n = static_cast<std::size_t>(x.cols());
  SparseRows rows = ToSparseRows(x);
  std::vector<double> labels(y.data(), y.data() + n);
  svm_problem problem{};
  problem.l = static_cast<int>(n);
  problem.y = labels.data();
  problem.x = rows.rows.data();
  const svm_parameter param = EpsilonSvrParameters(params, solver_tolerance);
  if (const char* error = svm_check_parameter(&problem, &param)) {
    throw InputError(fmt::format("SVR: libsvm rejected the parameters: {}", error));
  }
  libsvm_output.clear();
  svm_model* model = svm_train(&problem, &param);
  if (model == nullptr) throw Error("SVR: libsvm's svm_train returned no model");
  std::unique_ptr<svm_model, void (*)(svm_model*)> owner(model, [](svm_model* m) { svm_free_and_destroy_model(&m); });
  if (cost != nullptr) {
    const long long iterations = ParseIterations(libsvm_output);
    if (iterations < 0) {
      throw Error(
          "SVR: libsvm printed no iteration count: another print function replaced glide's "
          "(svm_set_print_string_function); internal::RouteLibsvmOutput() restores it");
    }
    cost->iterations = iterations;
    cost->work = static_cast<double>(cost->iterations) * static_cast<double>(n);
  }
  return LevelFromLibsvmModel(*model, params.sigma);
}

// The model points into the Impl's own arrays; the Impl lives on the heap, so moving the
// LibsvmModel (its unique_ptr) keeps those pointers valid.
struct LibsvmModel::Impl {
  SparseRows support_vectors;
  std::vector<double> coef;
  double* coef_ptr = nullptr;
  double rho = 0.0;
  svm_model model{};
};

LibsvmModel::LibsvmModel(const DistanceField& field, std::size_t level_index) {
  if (level_index >= field.level_count()) {
    throw InputError(fmt::format("LibsvmModel: level {} of a field with {} levels", level_index, field.level_count()));
  }
  const FieldLevel& level = field.levels()[level_index];
  const auto n = static_cast<std::size_t>(level.coefficients.size());
  impl_ = std::make_unique<Impl>();
  impl_->support_vectors = ToSparseRows(level.support_vectors);
  impl_->coef.assign(level.coefficients.data(), level.coefficients.data() + n);
  impl_->coef_ptr = impl_->coef.data();
  impl_->rho = -level.b;
  svm_model& m = impl_->model;
  m.param.svm_type = EPSILON_SVR;
  m.param.kernel_type = RBF;
  m.param.gamma = 1.0 / (2.0 * level.sigma * level.sigma);
  m.nr_class = 2;
  m.l = static_cast<int>(n);
  m.SV = impl_->support_vectors.rows.data();
  m.sv_coef = &impl_->coef_ptr;
  m.rho = &impl_->rho;
  m.free_sv = 0;
}

LibsvmModel::~LibsvmModel() = default;
LibsvmModel::LibsvmModel(LibsvmModel&&) noexcept = default;
LibsvmModel& LibsvmModel::operator=(LibsvmModel&&) noexcept = default;

double LibsvmModel::Predict(const Eigen::Vector3d& x) const {
  const svm_node q[4] = {{1, x.x()}, {2, x.y()}, {3, x.z()}, {-1, 0.0}};
  return svm_predict(&impl_->model, q);
}

}  // namespace internal

DistanceField TrainField(const TrainingSet& set, const SvrParameters& params, double solver_tolerance,
                         TrainCost* cost) {
  return DistanceField(std::vector<FieldLevel>{internal::TrainLevel(set.x, set.y, params, solver_tolerance, cost)},
                       set.region);
}

}  // namespace glide
