#pragma once
// The captured recordings of ../shared/data/real (outside the repository). Tests that need them
// skip with a message when the folder is absent (a checkout without ../shared), and fail as
// usual when it is present.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace cmx::testing {

inline std::string RealDataDir() { return std::string(CMX_SHARED_DATA) + "/real"; }
inline bool HaveRealData() { return std::filesystem::is_directory(RealDataDir()); }

}  // namespace cmx::testing

#define CMX_REQUIRE_REAL_DATA()                                                                   \
  do {                                                                                            \
    if (!::cmx::testing::HaveRealData()) GTEST_SKIP() << "no recordings at " << ::cmx::testing::RealDataDir(); \
  } while (0)
