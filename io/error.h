#pragma once
// The one error family of glide. Every reader and every set-up call that rejects its
// input throws one of these with a message naming the input and what was expected.

#include <stdexcept>
#include <string>

namespace glide {

/// Base of every error glide throws on purpose. Maps to exit code 1 (runtime failure).
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The user's input (a file, a flag, a value) is wrong. Maps to exit code 2.
class InputError : public Error {
 public:
  using Error::Error;
};

/// A safety gate refused to go on (penetration, unstable gains at run time). Exit code 3.
class SafetyError : public Error {
 public:
  using Error::Error;
};

}  // namespace glide
