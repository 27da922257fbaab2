#include "apps/report/html_report.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "io/atomic_file.h"
#include "io/error.h"

#ifndef GLIDE_REPORT_SOURCE_DIR
#define GLIDE_REPORT_SOURCE_DIR ""
#endif

namespace glide::report {
namespace {

constexpr const char* kPlotlyRelative = "node_modules/plotly.js-dist-min/plotly.min.js";

std::string ReadWhole(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(fmt::format("{}: cannot read plotly.js", path.string()));
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

// JSON placed inside <script>: "</" would end the element early; "<\/" is the same JSON string.
std::string ScriptSafeJson(const nlohmann::json& value) {
  std::string text = value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '<' && i + 1 < text.size() && text[i + 1] == '/') {
      out += "<\\/";
      ++i;
    } else {
      out += text[i];
    }
  }
  return out;
}

std::string FormatValue(double value) {
  if (!std::isfinite(value)) return "n/a";
  return fmt::format("{:.6g}", value);
}

constexpr const char* kStyle = R"(
body { font-family: system-ui, sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.6em; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.pass { color: #0a7a2f; font-weight: bold; }
.fail { color: #b3261e; font-weight: bold; }
.glide-plot { width: 100%; max-width: 1100px; height: 520px; }
#js-errors { color: #b3261e; white-space: pre-wrap; }
.caption { color: #555; font-size: 0.9em; }
)";

}  // namespace

std::optional<bool> MetricRow::Pass() const {
  if (!threshold) return std::nullopt;
  if (!std::isfinite(value)) return false;
  return upper_bound ? value <= *threshold : value >= *threshold;
}

Verdict JudgeMetrics(const std::vector<MetricRow>& rows) {
  Verdict verdict;
  for (const auto& row : rows) {
    const auto pass = row.Pass();
    if (!pass) continue;
    verdict.pass[row.key] = *pass;
    ++verdict.thresholded;
    if (*pass) {
      ++verdict.passed;
    } else {
      verdict.failing.push_back(row);
    }
  }
  return verdict;
}

std::string DescribeFailure(const MetricRow& row) {
  const std::string value = std::isfinite(row.value) ? fmt::format("{:.3g}", row.value) : "n/a";
  if (!row.threshold) return fmt::format("{} {}", row.key, value);
  return fmt::format("{} {} {} {:.3g}", row.key, value, row.upper_bound ? ">" : "<", *row.threshold);
}

std::string Verdict::Summary() const {
  if (AllPass()) return fmt::format("PASS: {} of {} thresholded metrics pass", passed, thresholded);
  std::vector<std::string> reasons;
  for (const auto& row : failing) reasons.push_back(DescribeFailure(row));
  return fmt::format("FAIL: {} of {} thresholded metrics fail ({})", thresholded - passed, thresholded,
                     fmt::join(reasons, ", "));
}

std::string EscapeHtml(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::filesystem::path FindPlotlyJs() {
  std::vector<std::string> tried;
  if (const char* env = std::getenv("GLIDE_PLOTLY_JS"); env != nullptr && *env != '\0') {
    const std::filesystem::path path(env);
    if (std::filesystem::is_regular_file(path)) return path;
    throw Error(fmt::format("GLIDE_PLOTLY_JS={} is not a file", env));
  }
  std::vector<std::filesystem::path> starts;
  std::error_code error;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", error);
  if (!error) starts.push_back(exe.parent_path());
  starts.push_back(std::filesystem::current_path(error));
  if (*GLIDE_REPORT_SOURCE_DIR != '\0') starts.emplace_back(GLIDE_REPORT_SOURCE_DIR);
  for (auto folder : starts) {
    while (!folder.empty()) {
      const auto candidate = folder / kPlotlyRelative;
      if (std::filesystem::is_regular_file(candidate, error)) return candidate;
      if (folder == folder.parent_path()) break;
      folder = folder.parent_path();
    }
    tried.push_back(folder.string());
  }
  throw Error(fmt::format(
      "plotly.js not found ({} under the executable's, the working and the source folder or their parents): run "
      "`npm ci` at glide's root (scripts/test does) or set GLIDE_PLOTLY_JS",
      kPlotlyRelative));
}

std::string RenderHtml(const HtmlReport& report, const HtmlOptions& options) {
  std::string html;
  html += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  html += fmt::format("<title>{}</title>\n<style>{}</style>\n", EscapeHtml(report.title), kStyle);
  // Before anything else runs: collect errors (--dump-dom hides the console).
  html += R"(<script>
window.glideErrors = [];
function glideShowErrors() {
  var box = document.getElementById('js-errors');
  if (box) box.textContent = window.glideErrors.join('\n');
}
window.onerror = function (message, source, line, column) {
  window.glideErrors.push(String(message) + ' (' + source + ':' + line + ':' + column + ')');
  glideShowErrors();
};
window.addEventListener('unhandledrejection', function (event) {
  window.glideErrors.push('unhandled rejection: ' + String(event.reason));
  glideShowErrors();
});
</script>
)";
  if (options.plotly_src) {
    html += fmt::format("<script src=\"{}\"></script>\n", EscapeHtml(*options.plotly_src));
  } else {
    html += "<script>\n" + ReadWhole(FindPlotlyJs()) + "\n</script>\n";
  }
  html += "</head>\n<body>\n";
  html += fmt::format("<h1>{}</h1>\n", EscapeHtml(report.title));
  html += "<div id=\"js-errors\"></div>\n<p id=\"render-status\">rendering</p>\n";
  for (const auto& note : report.notes) html += fmt::format("<p>{}</p>\n", EscapeHtml(note));

  if (!report.metrics.empty()) {
    html += "<h2>Metrics</h2>\n<table id=\"metrics\">\n<tr><th>metric</th><th>value</th><th>threshold</th>"
            "<th>result</th><th>meaning</th></tr>\n";
    // The failing rows first: what needs looking at is at the top of the table.
    std::vector<MetricRow> rows = report.metrics;
    std::stable_partition(rows.begin(), rows.end(), [](const MetricRow& r) { return r.Pass() == false; });
    for (const auto& row : rows) {
      const auto pass = row.Pass();
      const std::string threshold =
          row.threshold ? fmt::format("{} {}", row.upper_bound ? "&le;" : "&ge;", FormatValue(*row.threshold)) : "";
      const std::string result = !pass ? "" : (*pass ? "<span class=\"pass\">pass</span>" : "<span class=\"fail\">fail</span>");
      html += fmt::format("<tr><td><code>{}</code></td><td class=\"num\">{}</td><td class=\"num\">{}</td><td>{}</td>"
                          "<td>{}</td></tr>\n",
                          EscapeHtml(row.key), FormatValue(row.value), threshold, result,
                          EscapeHtml(row.description));
    }
    html += "</table>\n";
  }

  nlohmann::json specs = nlohmann::json::array();
  for (const auto& plot : report.plots) {
    html += fmt::format("<h2>{}</h2>\n<div class=\"glide-plot{}\" id=\"plot-{}\"></div>\n", EscapeHtml(plot.title),
                        plot.is_3d ? " glide-plot-3d" : "", EscapeHtml(plot.id));
    if (!plot.caption.empty()) html += fmt::format("<p class=\"caption\">{}</p>\n", EscapeHtml(plot.caption));
    specs.push_back({{"id", "plot-" + plot.id}, {"data", plot.data}, {"layout", plot.layout}});
  }
  html += "<script type=\"application/json\" id=\"plot-specs\">" + ScriptSafeJson(specs) + "</script>\n";
  html += R"(<script>
(function () {
  var specs = JSON.parse(document.getElementById('plot-specs').textContent);
  var status = document.getElementById('render-status');
  var done = 0;
  glideShowErrors();
  if (typeof Plotly === 'undefined') {
    window.glideErrors.push('plotly.js did not load');
    glideShowErrors();
    status.textContent = 'rendered 0 of ' + specs.length;
    return;
  }
  status.textContent = 'rendered 0 of ' + specs.length;
  specs.forEach(function (spec) {
    Plotly.newPlot(spec.id, spec.data, spec.layout, {responsive: true, displaylogo: false}).then(function () {
      done += 1;
      status.textContent = 'rendered ' + done + ' of ' + specs.length;
    }, function (error) {
      window.glideErrors.push('plot ' + spec.id + ': ' + String(error));
      glideShowErrors();
    });
  });
})();
</script>
</body>
</html>
)";
  return html;
}

void WriteHtmlReport(const std::filesystem::path& path, const HtmlReport& report, const HtmlOptions& options) {
  const std::string html = RenderHtml(report, options);
  WriteFileAtomically(path, [&](std::ostream& out) { out << html; });
}

}  // namespace glide::report
