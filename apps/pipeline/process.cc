#include "apps/pipeline/process.h"

#include <cstdlib>
#include <string>

#include <fmt/format.h>

#include "io/atomic_file.h"
#include "apps/pipeline/observed_views.h"
#include "io/capture.h"
#include "io/error.h"
#include "io/formats.h"
#include "surface/field_model.h"
#include "surface/observed_space.h"

namespace glide {

namespace fs = std::filesystem;

namespace {

// Test hook for the batch's isolation of items: when the environment variable
// GLIDE_TEST_CRASH_AT is "<item>:<stage>:<how>", the item dies at that stage (perceive: after
// perception, fit: after the fit, report: before the report) of std::abort (how = abort,
// SIGABRT) or of a store through a null pointer (how = segv, SIGSEGV; a sanitized build
// reports the store and ends the process itself instead).
void TestCrashPoint(const std::string& item, const std::string& stage) {
  const char* wanted = std::getenv("GLIDE_TEST_CRASH_AT");
  if (wanted == nullptr) return;
  const std::string spec = wanted;
  const std::string prefix = item + ":" + stage + ":";
  if (spec.rfind(prefix, 0) != 0) return;
  const std::string how = spec.substr(prefix.size());
  if (how == "abort") std::abort();
  if (how == "segv") {
    volatile int* volatile nowhere = nullptr;
    *nowhere = 1;
  }
}

}  // namespace

nlohmann::json ProcessItem(const BatchItem& item, const fs::path& item_out, const ProcessOptions& options,
                           const report::HtmlOptions& html) {
  PerceptionResult perceived;
  std::optional<TriangleMesh> truth;
  std::string what;
  std::optional<Capture> capture;
  if (item.kind == BatchItemKind::kCapture) {
    capture = ReadCapture(item.input);
    perceived = PerceiveCapture(*capture, options.perception);
    truth = capture->truth;
    what = CaptureDepthPath(item.input).string();
  } else {
    perceived = PerceiveContacts(ReadContactsCsv(item.input), options.perception);
    what = item.input.string();
  }
  TestCrashPoint(item.name, "perceive");
  WriteCloud(item_out / "cloud.ply", perceived.cloud);
  FieldFit fit = FitDistanceField(perceived.cloud, options.fit, what);
  AttachCaptureObservedSpace(fit.field, perceived, fit.stats.scale.noise, capture ? &*capture : nullptr);
  WriteFieldModel(item_out / "field.model", fit);
  TestCrashPoint(item.name, "fit");

  report::FieldReportInputs inputs;
  inputs.field_metadata = FieldModelMetadata(FieldModelJson(fit));
  inputs.cloud = perceived.cloud;
  inputs.truth = truth;
  inputs.model_name = "field.model";
  inputs.cloud_name = item.name;
  inputs.options = options.batch.options;
  inputs.seeds = {{"fit", options.fit.seed}};
  inputs.html = html;
  TestCrashPoint(item.name, "report");
  return report::WriteFieldReport(item_out, fit.field, inputs).metrics;
}

BatchResult ProcessDataset(const fs::path& dataset, const fs::path& out, const ProcessOptions& options) {
  // Validate the dataset before anything is written.
  (void)DiscoverBatchItems(dataset);
  std::error_code error;
  fs::create_directories(out, error);
  if (error) throw InputError(fmt::format("{}: cannot create the output folder: {}", out.string(), error.message()));
  // One plotly.js beside the reports (each would otherwise inline 4.7 MB).
  const fs::path plotly = out / "plotly.min.js";
  if (!fs::exists(plotly)) {
    AtomicOutput copy(plotly);
    fs::copy_file(report::FindPlotlyJs(), copy.temp_path(), fs::copy_options::overwrite_existing);
    copy.Commit();
  }
  report::HtmlOptions html;
  html.plotly_src = "../plotly.min.js";
  return RunBatch(
      dataset, out, [&](const BatchItem& item, const fs::path& item_out) { return ProcessItem(item, item_out, options, html); },
      options.batch);
}

}  // namespace glide
