// PerceptionOptions owns its validation and its JSON: every field of the struct, as
// perception/perception.h declares it, is in ToJson() under its own name, and nothing else.

#include <fstream>
// GCC 12 at -O1 (the sanitized build) warns of a maybe-uninitialized std::function inside
// libstdc++'s regex compiler; a false positive in the library's code.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <regex>
#pragma GCC diagnostic pop
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/error.h"
#include "perception/perception.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

// The data members of `struct PerceptionOptions { ... };` in perception/perception.h.
std::set<std::string> DeclaredFields() {
  std::ifstream in(test::SourceDir() / "perception/perception.h");
  std::stringstream text;
  text << in.rdbuf();
  const std::string header = text.str();
  const auto begin = header.find("struct PerceptionOptions {");
  const auto end = header.find("\n};", begin);
  EXPECT_NE(begin, std::string::npos);
  const std::string body = header.substr(begin, end - begin);
  // A member: a type, its name, an optional default, a semicolon; no parentheses (functions).
  const std::regex member(R"(^\s+[A-Za-z_0-9:<>, ]+?[ >]([a-z_0-9]+)( = [^;()]+)?;)");
  std::set<std::string> fields;
  std::istringstream lines(body);
  for (std::string line; std::getline(lines, line);) {
    std::smatch m;
    if (std::regex_search(line, m, member)) fields.insert(m[1]);
  }
  return fields;
}

TEST(PerceptionOptions, EveryFieldIsInTheJsonUnderItsName) {
  const std::set<std::string> fields = DeclaredFields();
  EXPECT_EQ(fields.size(), 29u) << "the struct gained or lost a field: ToJson() and this count must follow";
  const nlohmann::json j = PerceptionOptions{}.ToJson();
  std::set<std::string> keys;
  for (const auto& [key, value] : j.items()) keys.insert(key);
  EXPECT_EQ(keys, fields);
}

TEST(PerceptionOptions, JsonHoldsTheValues) {
  PerceptionOptions o;
  nlohmann::json j = o.ToJson();
  EXPECT_DOUBLE_EQ(j["voxel_size"].get<double>(), 0.004);
  EXPECT_EQ(j["plane_max_iterations"].get<int>(), 200);
  EXPECT_TRUE(j["remove_table"].get<bool>());
  EXPECT_TRUE(j["roi_min"].is_null());
  EXPECT_TRUE(j["viewpoint"].is_null());
  o.roi_min = Eigen::Vector3d(-0.1, -0.2, 0.0);
  o.roi_max = Eigen::Vector3d(0.1, 0.2, 0.3);
  o.tool_radius = 0.005;
  j = o.ToJson();
  EXPECT_EQ(j["roi_min"], nlohmann::json::array({-0.1, -0.2, 0.0}));
  EXPECT_EQ(j["roi_max"], nlohmann::json::array({0.1, 0.2, 0.3}));
  EXPECT_DOUBLE_EQ(j["tool_radius"].get<double>(), 0.005);
}

TEST(PerceptionOptions, ValidateNamesTheBadOption) {
  EXPECT_NO_THROW(PerceptionOptions{}.Validate());
  PerceptionOptions o;
  o.voxel_size = -1.0;
  try {
    o.Validate();
    FAIL() << "a negative voxel size was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("voxel_size"), std::string::npos) << e.what();
  }
  o = PerceptionOptions{};
  o.roi_min = Eigen::Vector3d::Zero();
  EXPECT_THROW(o.Validate(), InputError);  // one corner without the other
}

}  // namespace
}  // namespace glide
