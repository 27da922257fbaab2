// `glide field eval --model MODEL --points Q.csv --out F.csv`: Gamma, the outward normal and
// a validity flag at query points (docs/model-format.md, docs/formats.md).

#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "apps/cli/cli_common.h"
#include "io/atomic_file.h"
#include "io/formats.h"
#include "surface/field_model.h"

namespace glide::cli {
namespace {

struct EvalArgs {
  std::string model;
  std::string points;
  std::string out;
};

void RunEval(const EvalArgs& args) {
  const FieldModel model = ReadFieldModel(args.model);
  const Eigen::Matrix3Xd x = ReadPointsCsv(args.points);
  std::vector<FieldSample> samples;
  model.field.EvaluateBatch(x, samples);
  long long valid = 0;
  WriteFileAtomically(args.out, [&](std::ostream& out) {
    out << "x,y,z,gamma,nx,ny,nz,valid\n";
    for (Eigen::Index i = 0; i < x.cols(); ++i) {
      const FieldSample& s = samples[static_cast<std::size_t>(i)];
      const bool ok = s.status == FieldStatus::kOk;
      valid += ok ? 1 : 0;
      out << fmt::format("{},{},{},{},{},{},{},{}\n", x(0, i), x(1, i), x(2, i), s.gamma, s.normal.x(), s.normal.y(),
                         s.normal.z(), ok ? 1 : 0);
    }
  });
  spdlog::info("field eval: {} points, {} valid (trusted region, usable gradient), wrote {}", x.cols(), valid,
               args.out);
}

}  // namespace

void RegisterField(CLI::App& app) {
  CLI::App* field = app.add_subcommand("field", "Use a fitted distance field");
  field->require_subcommand(1);
  auto args = std::make_shared<EvalArgs>();
  CLI::App* eval = field->add_subcommand("eval", "Evaluate Gamma and the outward normal at query points");
  eval->add_option("--model", args->model, "Model file from `glide fit`")->required();
  eval->add_option("--points", args->points, "Query points CSV x,y,z [m, base frame]")->required();
  eval->add_option("--out", args->out, "Output CSV x,y,z,gamma,nx,ny,nz,valid")->required();
  AddCommonOptions(eval);
  eval->callback([args] { RunEval(*args); });
}

}  // namespace glide::cli
