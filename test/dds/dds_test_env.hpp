#pragma once
// DDS tests: loopback-only Cyclone DDS configuration (cyclonedds-loopback.xml) and a domain id and a
// topic namespace of their own per test, so tests running in parallel do not cross.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <functional>
#include <string>
#include <thread>

namespace pivot::dds::test {

/// Points CYCLONEDDS_URI at the loopback configuration (before the first participant is made).
inline void useLoopback() { ::setenv("CYCLONEDDS_URI", "file://" PIVOT_DDS_LOOPBACK_CONFIG, 1); }

/// A domain id 1…200 from the running test's name.
inline int testDomainId() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string name = std::string(info->test_suite_name()) + "." + info->name();
  return 1 + static_cast<int>(std::hash<std::string>{}(name) % 200);
}

/// A topic namespace from the running test's name ("lbr_Suite_Name").
inline std::string testNamespace(const std::string& prefix) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return prefix + "_" + info->test_suite_name() + "_" + info->name();
}

/// Polls @p condition every millisecond for at most @p timeout_s.
inline bool waitFor(const std::function<bool()>& condition, double timeout_s = 5.0) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return condition();
}

}  // namespace pivot::dds::test
