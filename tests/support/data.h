#pragma once
// Tests that read ../shared/data skip visibly when it is absent, and fail
// instead when CAIRN_REQUIRE_DATA=1 (CI), so a run without data can never
// pass for one with it.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>

namespace cairn::testing {

inline bool DataRequired() {
  const char* v = std::getenv("CAIRN_REQUIRE_DATA");
  return v && std::strcmp(v, "1") == 0;
}

}  // namespace cairn::testing

// Use in a test body or SetUp: skips (or fails under CAIRN_REQUIRE_DATA=1)
// when `have` is false.
#define CAIRN_NEED_DATA(have, what)                                                                         \
  do {                                                                                                      \
    if (!(have)) {                                                                                          \
      if (::cairn::testing::DataRequired()) FAIL() << "missing test data (CAIRN_REQUIRE_DATA=1): " << what; \
      GTEST_SKIP() << "missing test data: " << what;                                                        \
    }                                                                                                       \
  } while (0)
