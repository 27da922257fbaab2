#include "apps/cli/cli_common.h"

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

// CLI11 reads INI/TOML config files; glide's config files are YAML or JSON (JSON is
// read as YAML's flow style). Keys are long option names, with or without dashes.
class YamlConfig : public CLI::Config {
 public:
  std::string to_config(const CLI::App* app, bool default_also, bool /*write_description*/,
                        std::string /*prefix*/) const override {
    YAML::Emitter out;
    out << YAML::BeginMap;
    for (const CLI::Option* opt : app->get_options()) {
      if (opt->get_lnames().empty() || !opt->get_configurable()) continue;
      const std::string value = opt->as<std::string>();
      if (value.empty() && !default_also) continue;
      out << YAML::Key << opt->get_lnames().front() << YAML::Value << value;
    }
    out << YAML::EndMap;
    return out.c_str();
  }

  std::vector<CLI::ConfigItem> from_config(std::istream& input) const override {
    YAML::Node root;
    try {
      root = YAML::Load(input);
    } catch (const YAML::Exception& e) {
      throw CLI::ConversionError(fmt::format("config file is not valid YAML or JSON: {}", e.what()));
    }
    std::vector<CLI::ConfigItem> items;
    if (root.IsNull()) return items;
    if (!root.IsMap()) throw CLI::ConversionError("config file must be a map of option names to values");
    for (const auto& entry : root) {
      CLI::ConfigItem item;
      item.name = entry.first.as<std::string>();
      while (!item.name.empty() && item.name.front() == '-') item.name.erase(0, 1);
      const YAML::Node& value = entry.second;
      if (value.IsSequence()) {
        for (const auto& element : value) item.inputs.push_back(element.as<std::string>());
      } else if (value.IsScalar()) {
        item.inputs.push_back(value.as<std::string>());
      } else {
        throw CLI::ConversionError(fmt::format("config key '{}' must be a value or a list", item.name));
      }
      items.push_back(std::move(item));
    }
    return items;
  }
};

}  // namespace

void AddCommonOptions(CLI::App* command) {
  command->config_formatter(std::make_shared<YamlConfig>());
  command->set_config("--config", "", "YAML or JSON file setting any option by its long name");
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
