#pragma once
// Shared pieces of the thin `glide` CLI: common flags (--config, --verbose, --quiet),
// parsing of "x,y,z" vectors, and the exit-code contract of docs/cli.md:
// 0 ok, 1 runtime failure, 2 bad input or usage, 3 a safety gate refused.

#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Core>

namespace glide::cli {

/// Thrown by a command to end with a given exit code after it has printed its reason.
struct ExitCode {
  int code;
};

/// Adds --config FILE (YAML or JSON: keys are the long option names), --verbose, --quiet.
void AddCommonOptions(CLI::App* command);

/// Replaces `--config FILE` in the arguments (program name excluded) by the options the
/// file sets: each key `name: value` becomes `--name value` (lists repeat the option,
/// `true` is a bare flag, `false` is left out), appended after the command line's own
/// arguments, and skipped where the command line sets the same option.
/// @throws InputError naming the file when it cannot be read or is not a map of values.
std::vector<std::string> ExpandConfigFile(std::vector<std::string> args);

/// Parses "x,y,z" (metres). @throws InputError naming `what`.
Eigen::Vector3d ParseVector3(const std::string& text, const std::string& what);

/// CLI11 validator accepting "x,y,z" with three finite numbers.
const CLI::Validator& Vector3Validator();

}  // namespace glide::cli
