#include "apps/cli/cli_common.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include "io/error.h"

namespace glide::cli {
namespace {

// A CLI11 validator of a number: `ok` says whether the finite value is accepted.
CLI::Validator NumberValidator(const char* help, const char* expected, bool (*ok)(double)) {
  return CLI::Validator(
      [expected, ok](std::string& text) -> std::string {
        double value = 0.0;
        try {
          std::size_t used = 0;
          value = std::stod(text, &used);
          if (text.find_first_not_of(" \t", used) != std::string::npos) throw std::invalid_argument("");
        } catch (const std::exception&) {
          return fmt::format("'{}' is not a number (expected {})", text, expected);
        }
        if (!std::isfinite(value) || !ok(value)) return fmt::format("{} (expected {})", text, expected);
        return {};
      },
      help);
}

}  // namespace

const CLI::Validator& FiniteNumber() {
  static const CLI::Validator v = NumberValidator("FINITE", "a finite number", [](double) { return true; });
  return v;
}
const CLI::Validator& PositiveNumber() {
  static const CLI::Validator v = NumberValidator("POSITIVE", "a number > 0", [](double x) { return x > 0.0; });
  return v;
}
const CLI::Validator& NonNegativeNumber() {
  static const CLI::Validator v = NumberValidator("NONNEGATIVE", "a number >= 0", [](double x) { return x >= 0.0; });
  return v;
}
const CLI::Validator& FractionNumber() {
  static const CLI::Validator v = NumberValidator("IN [0,1]", "a number in [0, 1]", [](double x) { return x >= 0.0 && x <= 1.0; });
  return v;
}

const CLI::Validator& SeedNumber() {
  static const CLI::Validator v(
      [](std::string& text) -> std::string {
        const bool digits = !text.empty() && text.size() <= 20 &&
                            text.find_first_not_of("0123456789") == std::string::npos;
        return digits ? std::string() : fmt::format("'{}' is not a seed (expected a whole number >= 0)", text);
      },
      "SEED");
  return v;
}

void RethrowNamingOptions(const OptionNames& names) {
  try {
    throw;
  } catch (const InputError& e) {
    const std::string message = e.what();
    // The longest field name the message holds as a whole word ("max_depth_m" before "depth_m").
    const std::pair<std::string, std::string>* best = nullptr;
    for (const auto& entry : names) {
      const std::string& field = entry.first;
      for (std::size_t at = message.find(field); at != std::string::npos; at = message.find(field, at + 1)) {
        const auto word = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; };
        const bool starts = at == 0 || !word(message[at - 1]);
        const bool ends = at + field.size() >= message.size() || !word(message[at + field.size()]);
        if (starts && ends && (best == nullptr || field.size() > best->first.size())) best = &entry;
      }
    }
    if (best == nullptr) throw;
    throw InputError(fmt::format("{}: {}", best->second, message));
  }
}

void RethrowNamingOption(const std::string& option) {
  try {
    throw;
  } catch (const InputError& e) {
    throw InputError(fmt::format("{}: {}", option, e.what()));
  } catch (const std::invalid_argument& e) {
    throw InputError(fmt::format("{}: {}", option, e.what()));
  }
}

void AddCommonOptions(CLI::App* command) {
  // Consumed by ExpandConfigFile before parsing; declared here so --help lists it.
  command->add_option("--config", "YAML or JSON file setting any option by its long name (flags on the command line "
                                  "win)");
  command->add_flag_callback("-v,--verbose", [] { spdlog::set_level(spdlog::level::debug); }, "Log every stage in detail");
  command->add_flag_callback("-q,--quiet", [] { spdlog::set_level(spdlog::level::warn); }, "Log warnings and errors only");
}

std::vector<double> ParseNumbers(const std::string& text, const std::string& what, std::size_t count,
                                 const std::string& form, const std::string& count_words) {
  std::vector<double> values;
  std::stringstream stream(text);
  std::string token;
  while (std::getline(stream, token, ',')) {
    try {
      std::size_t used = 0;
      const double value = std::stod(token, &used);
      if (used != token.size() && token.find_first_not_of(" \t", used) != std::string::npos) throw std::invalid_argument("");
      values.push_back(value);
    } catch (const std::exception&) {
      throw InputError(fmt::format("{}: '{}' is not a number (expected {})", what, token, form));
    }
  }
  if (values.size() != count) {
    throw InputError(fmt::format("{}: expected {}, got '{}'", what, count_words, text));
  }
  for (double v : values) {
    if (!std::isfinite(v)) throw InputError(fmt::format("{}: '{}' has a non-finite number", what, text));
  }
  return values;
}

Eigen::Vector3d ParseVector3(const std::string& text, const std::string& what) {
  const std::vector<double> v = ParseNumbers(text, what, 3, "x,y,z in metres", "three numbers x,y,z");
  return {v[0], v[1], v[2]};
}

const CLI::Validator& Vector3Validator() {
  static const CLI::Validator validator(
      [](std::string& text) -> std::string {
        try {
          ParseVector3(text, "value");
        } catch (const std::exception& e) {
          // CLI11 puts the option's name first: "--from: expected three numbers x,y,z, got '0.3,0.1'".
          const std::string message = e.what();
          return message.rfind("value: ", 0) == 0 ? message.substr(7) : message;
        }
        return {};
      },
      "X,Y,Z");
  return validator;
}

}  // namespace glide::cli

namespace glide::cli {

namespace {

// The subcommand the arguments select (e.g. `camera import`), or nullptr without `app`.
const CLI::App* SelectedSubcommand(const std::vector<std::string>& args, const CLI::App* app) {
  if (app == nullptr) return nullptr;
  const CLI::App* current = app;
  for (const auto& a : args) {
    for (const CLI::App* sub : current->get_subcommands(std::function<bool(const CLI::App*)>{})) {
      if (sub->check_name(a)) {
        current = sub;
        break;
      }
    }
  }
  return current == app ? nullptr : current;
}

std::string CommandName(const CLI::App* sub) {
  std::string name;
  for (const CLI::App* a = sub; a != nullptr; a = a->get_parent()) {
    name = name.empty() ? a->get_name() : a->get_name() + " " + name;
  }
  return name;
}

}  // namespace

std::string NameConfigFile(const std::string& message, const ConfigOrigin& origin) {
  if (origin.path.empty()) return message;
  for (const auto& flag : origin.options) {
    for (std::size_t at = message.find(flag); at != std::string::npos; at = message.find(flag, at + 1)) {
      const std::size_t end = at + flag.size();
      const bool whole = end >= message.size() || !(std::isalnum(static_cast<unsigned char>(message[end])) ||
                                                    message[end] == '-' || message[end] == '_');
      if (whole) return fmt::format("{} ({} is set by config file {})", message, flag, origin.path);
    }
  }
  return message;
}

std::vector<std::string> ExpandConfigFile(std::vector<std::string> args, const CLI::App* app,
                                          ConfigOrigin* from_file) {
  std::string path;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--config") {
      if (i + 1 >= args.size()) throw InputError("--config: expected a YAML or JSON file after it");
      path = args[i + 1];
      args.erase(args.begin() + static_cast<std::ptrdiff_t>(i), args.begin() + static_cast<std::ptrdiff_t>(i) + 2);
      break;
    }
    if (args[i].rfind("--config=", 0) == 0) {
      path = args[i].substr(9);
      args.erase(args.begin() + static_cast<std::ptrdiff_t>(i));
      break;
    }
  }
  if (path.empty()) return args;
  if (from_file != nullptr) from_file->path = path;
  const CLI::App* command = SelectedSubcommand(args, app);
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot read the config file", path));
  YAML::Node root;
  try {
    root = YAML::Load(in);
  } catch (const YAML::Exception& e) {
    throw InputError(fmt::format("{}: not valid YAML or JSON: {}", path, e.what()));
  }
  if (root.IsNull()) return args;
  if (!root.IsMap()) throw InputError(fmt::format("{}: expected a map of option names to values", path));
  // Options given on the command line win over the file's.
  auto given = [&](const std::string& flag) {
    for (const auto& a : args) {
      if (a == flag || a.rfind(flag + "=", 0) == 0) return true;
    }
    return false;
  };
  for (const auto& entry : root) {
    // YAML allows any node as a key (`? [a, b]`); as<std::string>() would throw yaml-cpp's
    // own exception on one that is not a scalar.
    if (!entry.first.IsScalar()) {
      throw InputError(fmt::format("{}: line {}: a key is not an option name (expected a plain word)", path,
                                   entry.first.Mark().line + 1));
    }
    std::string name = entry.first.as<std::string>();
    while (!name.empty() && name.front() == '-') name.erase(0, 1);
    std::replace(name.begin(), name.end(), '_', '-');
    if (name.empty() || name == "config") {
      throw InputError(fmt::format("{}: key '{}' is not an option name", path, entry.first.as<std::string>()));
    }
    const std::string flag = "--" + name;
    const CLI::Option* option = command != nullptr ? command->get_option_no_throw(flag) : nullptr;
    if (command != nullptr && option == nullptr) {
      throw InputError(fmt::format("{}: line {}: key '{}' is not an option of `{}` (see glide {} --help)", path,
                                   entry.first.Mark().line + 1, entry.first.as<std::string>(), CommandName(command),
                                   CommandName(command).substr(6)));
    }
    if (given(flag)) continue;
    if (from_file != nullptr) from_file->options.push_back(flag);
    const YAML::Node& value = entry.second;
    if (value.IsScalar()) {
      const std::string text = value.as<std::string>();
      if (text == "true") {
        args.push_back(flag);
      } else if (text != "false") {
        args.push_back(flag);
        args.push_back(text);
      }
    } else if (value.IsSequence()) {
      std::vector<std::string> elements;
      for (const auto& element : value) {
        if (!element.IsScalar()) throw InputError(fmt::format("{}: key '{}' must hold plain values", path, name));
        elements.push_back(element.as<std::string>());
      }
      if (option != nullptr && option->get_expected_max() <= 1) {
        // One value (a point x,y,z): the list is its comma-separated components.
        std::string joined;
        for (const auto& e : elements) joined += (joined.empty() ? "" : ",") + e;
        args.push_back(flag);
        args.push_back(joined);
      } else {
        for (const auto& e : elements) {
          args.push_back(flag);
          args.push_back(e);
        }
      }
    } else {
      throw InputError(fmt::format("{}: key '{}' must be a value or a list of values", path, name));
    }
  }
  return args;
}

}  // namespace glide::cli
