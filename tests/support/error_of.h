#pragma once

/// @file
/// The message of what a call throws, for tests that check an error's text.

#include <exception>
#include <functional>
#include <string>

namespace cubreach::test_support {

/// what() of the exception `f` throws, or "(no error)" when it returns.
inline std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace cubreach::test_support
