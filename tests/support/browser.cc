#include "tests/support/browser.h"

#include <algorithm>
#include <cstdlib>

#include <fmt/format.h>
#include <gtest/gtest.h>

namespace glide::test {

bool ChromiumInstalled() { return std::system("command -v chromium >/dev/null 2>&1") == 0; }

std::string DumpDom(const std::filesystem::path& html, const TempDir& scratch) {
  const auto profile = scratch / "chromium-profile";
  const auto out = scratch / "dom.html";
  const std::string command = fmt::format(
      "timeout 120 chromium --headless --no-sandbox --disable-gpu --enable-unsafe-swiftshader "
      "--disable-background-networking --disable-component-update --disable-sync --no-first-run "
      "--user-data-dir='{}' --virtual-time-budget=8000 --dump-dom 'file://{}' > '{}' 2>/dev/null",
      profile.string(), std::filesystem::absolute(html).string(), out.string());
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  return ReadText(out);
}

std::string StripScripts(const std::string& dom) {
  std::string out;
  std::size_t at = 0;
  while (true) {
    const auto open = dom.find("<script", at);
    out += dom.substr(at, open == std::string::npos ? std::string::npos : open - at);
    if (open == std::string::npos) break;
    const auto close = dom.find("</script>", open);
    if (close == std::string::npos) break;
    at = close + 9;
  }
  return out;
}

void ExpectReportRendered(const std::string& dom, const std::vector<std::string>& ids,
                          const std::vector<std::string>& ids_3d) {
  ASSERT_FALSE(dom.empty());
  const auto errors = dom.find("js-errors");
  ASSERT_NE(errors, std::string::npos) << "the page has no #js-errors element";
  EXPECT_NE(dom.find("<div id=\"js-errors\"></div>"), std::string::npos) << dom.substr(errors, 400);
  const auto status = dom.find("render-status");
  EXPECT_NE(dom.find(fmt::format("rendered {0} of {0}", ids.size())), std::string::npos)
      << (status == std::string::npos ? std::string("no #render-status") : dom.substr(status, 200));
  for (const auto& id : ids) {
    const auto start = dom.find(fmt::format("id=\"plot-{}\"", id));
    ASSERT_NE(start, std::string::npos) << id;
    const auto end = dom.find("<h2>", start);
    const std::string block = dom.substr(start, end == std::string::npos ? std::string::npos : end - start);
    EXPECT_NE(block.find("plot-container"), std::string::npos) << id << ": plotly drew nothing";
    if (std::find(ids_3d.begin(), ids_3d.end(), id) != ids_3d.end()) {
      EXPECT_NE(block.find("<canvas"), std::string::npos) << id << ": no WebGL canvas";
    }
  }
  EXPECT_EQ(dom.find("no-webgl"), std::string::npos) << "plotly says WebGL is unavailable";
}

}  // namespace glide::test
