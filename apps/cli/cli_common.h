#pragma once
// Shared pieces of the thin `glide` CLI: common flags (--config, --verbose, --quiet),
// parsing of "x,y,z" vectors, and the exit-code contract of docs/cli.md:
// 0 ok, 1 runtime failure, 2 bad input or usage, 3 a safety gate refused.

#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Core>

namespace glide::cli {

/// Thrown by a command to end with a given exit code after it has printed its reason.
struct ExitCode {
  int code;
};

/// The help of --unresolved-slope (glide control and glide run).
inline constexpr const char* kUnresolvedSlopeHelp =
    "The steepest slope of the true surface against the field that the feed is sized for: in contact the reference "
    "slides no faster than 1 N / (b * slope), b the damping scheduled for the measured stiffness (0: off)";

/// Adds --config FILE (YAML or JSON: keys are the long option names), --verbose, --quiet.
void AddCommonOptions(CLI::App* command);

/// Replaces `--config FILE` in the arguments (program name excluded) by the options the
/// file sets: each key `name: value` becomes `--name value` (lists repeat the option,
/// `true` is a bare flag, `false` is left out), appended after the command line's own
/// arguments, and skipped where the command line sets the same option.
/// With `app` (the `glide` command), each key must be an option of the subcommand the
/// arguments name, and a list given to an option that takes one value is joined by commas
/// (`from: [0.393, 0.123, 0.160]` is `--from 0.393,0.123,0.160`). `from_file` (optional)
/// receives the path and the options the file set, for errors to name the file.
/// @throws InputError naming the file when it cannot be read, is not a map of values, or
/// has a key that is no option.
struct ConfigOrigin {
  std::string path;                  // empty: no --config
  std::vector<std::string> options;  // "--sigma", ... as the file set them
};
std::vector<std::string> ExpandConfigFile(std::vector<std::string> args, const CLI::App* app = nullptr,
                                          ConfigOrigin* from_file = nullptr);

/// `message` with "(--name is set by config file PATH)" appended when it names an option the
/// config file set.
std::string NameConfigFile(const std::string& message, const ConfigOrigin& origin);

/// Parses exactly `count` comma-separated finite numbers; `form` ("x,y,z in metres") and
/// `count_words` ("three numbers x,y,z") word the messages. @throws InputError naming `what`.
std::vector<double> ParseNumbers(const std::string& text, const std::string& what, std::size_t count,
                                 const std::string& form, const std::string& count_words);
/// Parses "x,y,z" (metres). @throws InputError naming `what`.
Eigen::Vector3d ParseVector3(const std::string& text, const std::string& what);

/// CLI11 validator accepting "x,y,z" with three finite numbers.
const CLI::Validator& Vector3Validator();

/// CLI11 validators of a number option, checked while the command line is parsed (before
/// any file is read); CLI11 names the option in the error (exit 2).
const CLI::Validator& FiniteNumber();      // any finite number (no nan, inf)
const CLI::Validator& PositiveNumber();    // finite and > 0
const CLI::Validator& NonNegativeNumber(); // finite and >= 0
const CLI::Validator& FractionNumber();    // finite, in [0, 1]
const CLI::Validator& SeedNumber();        // a whole number >= 0 (digits only: "-1" does not wrap)

/// Rethrows an InputError (or std::invalid_argument) of `check` with `option` first, so
/// that an options struct's own validation names the command-line option it came from.
template <typename F>
void NamingOption(const std::string& option, F&& check);

void RethrowNamingOption(const std::string& option);

/// Field names of an options struct (as its Validate function's messages spell them, e.g.
/// "voxel_size") to the command-line options that set them ("--voxel-size").
using OptionNames = std::vector<std::pair<std::string, std::string>>;

/// Runs `check`; an InputError whose message names one of the fields is rethrown with that
/// field's option first ("--voxel-size: perception option voxel_size = -1 ...").
template <typename F>
void NamingOptions(const OptionNames& names, F&& check);

void RethrowNamingOptions(const OptionNames& names);

template <typename F>
void NamingOptions(const OptionNames& names, F&& check) {
  try {
    check();
  } catch (...) {
    RethrowNamingOptions(names);
  }
}

template <typename F>
void NamingOption(const std::string& option, F&& check) {
  try {
    check();
  } catch (...) {
    RethrowNamingOption(option);
  }
}

}  // namespace glide::cli
