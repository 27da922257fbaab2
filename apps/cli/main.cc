// The `glide` command. Thin: each subcommand (cmd_<name>.cc) parses its options and calls
// library code; this file maps every failure to one line on stderr and an exit code.

#include <algorithm>
#include <cstdio>
#include <vector>
#include <exception>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "apps/cli/cli_common.h"
#include "io/error.h"
#include "io/heap.h"
#include "io/version.h"

namespace glide::cli {
#define GLIDE_COMMAND(Name) void Register##Name(CLI::App& app);
#include "commands.inc"
#undef GLIDE_COMMAND
}  // namespace glide::cli

namespace {

std::string OneLine(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  while (!text.empty() && text.back() == ' ') text.pop_back();
  return text;
}

int Fail(int code, const std::string& message) {
  std::fprintf(stderr, "glide: error: %s\n", OneLine(message).c_str());
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  glide::KeepFreedMemory();
  auto logger = spdlog::stderr_color_mt("glide");
  spdlog::set_default_logger(logger);
  spdlog::set_pattern("[%l] %v");
  spdlog::set_level(spdlog::level::info);

  CLI::App app{"glide: robotic polishing from a depth frame or taught contacts", "glide"};
  app.set_version_flag("--version", fmt::format("glide {} ({})", glide::GlideVersion(), glide::GlideCommit()));
  app.require_subcommand(1);
  app.footer("Exit codes: 0 ok, 1 runtime failure (or a failed verdict with --strict), 2 bad input or usage, 3 a "
             "safety gate refused.");
#define GLIDE_COMMAND(Name) glide::cli::Register##Name(app);
#include "commands.inc"
#undef GLIDE_COMMAND

  glide::cli::ConfigOrigin config;
  // An error about an option the config file set names the file.
  const auto Fail = [&config](int code, const std::string& message) {
    return ::Fail(code, glide::cli::NameConfigFile(message, config));
  };
  try {
    std::vector<std::string> args =
        glide::cli::ExpandConfigFile(std::vector<std::string>(argv + 1, argv + argc), &app, &config);
    std::reverse(args.begin(), args.end());  // CLI11 takes the arguments last first
    app.parse(args);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return Fail(2, e.what());
  } catch (const glide::cli::ExitCode& e) {
    return e.code;
  } catch (const glide::InputError& e) {
    return Fail(2, e.what());
  } catch (const glide::SafetyError& e) {
    return Fail(3, e.what());
  } catch (const std::invalid_argument& e) {
    return Fail(2, e.what());
  } catch (const std::exception& e) {
    return Fail(1, e.what());
  }
  return 0;
}
