#pragma once
// Shared helpers for tests: temp folders and the path of ../shared/data.
#include <gtest/gtest.h>

#include <filesystem>
#include <random>
#include <string>

#include "support/data.h"

namespace cairn::test {

inline std::string SharedData(const std::string& rel) { return std::string(CAIRN_SHARED_DATA) + "/" + rel; }

// Skips the calling test when the shared data is absent (fails instead
// under CAIRN_REQUIRE_DATA=1, see support/data.h).
#define CAIRN_REQUIRE_SHARED(rel)                                          \
  CAIRN_NEED_DATA(std::filesystem::exists(::cairn::test::SharedData(rel)), \
                  ::cairn::test::SharedData(rel) << " (tests read ../shared/data beside the repository)")

class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() / ("cairn-test-" + std::to_string(rd()) + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace cairn::test
