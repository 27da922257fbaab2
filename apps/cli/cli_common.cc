#include "apps/cli/cli_common.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include "io/error.h"

namespace glide::cli {
namespace {

}  // namespace

void AddCommonOptions(CLI::App* command) {
  // Consumed by ExpandConfigFile before parsing; declared here so --help lists it.
  command->add_option("--config", "YAML or JSON file setting any option by its long name (flags on the command line "
                                  "win)");
  command->add_flag_callback("-v,--verbose", [] { spdlog::set_level(spdlog::level::debug); }, "Log every stage in detail");
  command->add_flag_callback("-q,--quiet", [] { spdlog::set_level(spdlog::level::warn); }, "Log warnings and errors only");
}

Eigen::Vector3d ParseVector3(const std::string& text, const std::string& what) {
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
      throw InputError(fmt::format("{}: '{}' is not a number (expected x,y,z in metres)", what, token));
    }
  }
  if (values.size() != 3) {
    throw InputError(fmt::format("{}: expected three numbers x,y,z, got '{}'", what, text));
  }
  for (double v : values) {
    if (!std::isfinite(v)) throw InputError(fmt::format("{}: '{}' has a non-finite number", what, text));
  }
  return {values[0], values[1], values[2]};
}

const CLI::Validator& Vector3Validator() {
  static const CLI::Validator validator(
      [](std::string& text) -> std::string {
        try {
          ParseVector3(text, "value");
        } catch (const std::exception& e) {
          return e.what();
        }
        return {};
      },
      "X,Y,Z");
  return validator;
}

}  // namespace glide::cli

namespace glide::cli {

std::vector<std::string> ExpandConfigFile(std::vector<std::string> args) {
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
    if (given(flag)) continue;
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
      for (const auto& element : value) {
        if (!element.IsScalar()) throw InputError(fmt::format("{}: key '{}' must hold plain values", path, name));
        args.push_back(flag);
        args.push_back(element.as<std::string>());
      }
    } else {
      throw InputError(fmt::format("{}: key '{}' must be a value or a list of values", path, name));
    }
  }
  return args;
}

}  // namespace glide::cli
