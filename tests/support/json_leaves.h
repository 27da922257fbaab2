#pragma once
// The leaves of a JSON document, for the tests that check an options struct's ToJson records
// every field: each test names the struct's fields in a structured binding (which stops
// compiling when a field is added or removed), gives each a distinctive value, and checks the
// value under its key and that the record holds no more leaves than the struct has fields.

#include <cstddef>

#include <nlohmann/json.hpp>

namespace glide::test {

/// The values of `j` that are not objects, nested objects flattened; an array is one leaf
/// (a vector field), and so is null (an unset optional).
inline std::size_t CountLeaves(const nlohmann::json& j) {
  if (!j.is_object()) return 1;
  std::size_t leaves = 0;
  for (const auto& [key, value] : j.items()) leaves += CountLeaves(value);
  return leaves;
}

}  // namespace glide::test
