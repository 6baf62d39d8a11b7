#pragma once
// Where tests find ../shared/data (real images) and pivot's models.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace pivot::test {

/// $PIVOT_TEST_DATA, else ../shared/data relative to the project root.
inline std::filesystem::path dataDirectory() {
  if (const char* env = std::getenv("PIVOT_TEST_DATA"); env && *env) return env;
  return PIVOT_TEST_DATA_DEFAULT;
}

/// The path of a file or folder under the data directory, or empty when absent.
inline std::filesystem::path dataPath(const std::string& relative) {
  const auto path = dataDirectory() / relative;
  return std::filesystem::exists(path) ? path : std::filesystem::path{};
}

inline std::string modelsDirectory() { return PIVOT_TEST_MODELS_DIR; }
inline std::string urdfPath() { return modelsDirectory() + "/lbr_med7_r800_storz.urdf"; }
/// The 6-joint arm: a UR5e carrying the same scopes.
inline std::string ur5eUrdfPath() { return modelsDirectory() + "/ur5e_storz.urdf"; }

}  // namespace pivot::test

/// Skips the current test, with the reason, when the real-data fixture @p relative is absent.
#define PIVOT_REQUIRE_DATA(path_var, relative)                                                            \
  const std::filesystem::path path_var = ::pivot::test::dataPath(relative);                               \
  if (path_var.empty())                                                                                   \
  GTEST_SKIP() << "real data '" << (relative) << "' not found under " << ::pivot::test::dataDirectory()    \
               << " (set PIVOT_TEST_DATA)"
