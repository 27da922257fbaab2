#pragma once
// Opening a glide report in headless Chromium (headless, no sandbox, no GPU) and checking
// that every plot rendered.

#include <filesystem>
#include <string>
#include <vector>

#include "tests/support/test_support.h"

namespace glide::test {

/// True if Debian's `chromium` is on the PATH (scripts/test installs it).
bool ChromiumInstalled();

/// Headless Chromium's DOM of a page after 8 s of virtual time, with a fresh profile in `scratch`.
std::string DumpDom(const std::filesystem::path& html, const TempDir& scratch);

/// The DOM without the text of its <script> elements (plotly's source holds "no-webgl").
std::string StripScripts(const std::string& dom);

/// Expects a report DOM (StripScripts'd) with no JavaScript error, "rendered N of N" for
/// the plots `ids` (each drawn by plotly), a WebGL canvas in each of `ids_3d`, and no
/// `no-webgl` notice.
void ExpectReportRendered(const std::string& dom, const std::vector<std::string>& ids,
                          const std::vector<std::string>& ids_3d);

}  // namespace glide::test
