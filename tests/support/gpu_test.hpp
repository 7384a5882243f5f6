#pragma once
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "slaim/gpu/context.hpp"

namespace slaim::test {

// Before the first Vulkan call of a test that makes its own instance, as an application would:
// the driver the build chose for tests (lavapipe), unless the environment chose one.
void select_test_driver();

// The context every GPU test shares: lavapipe (set by CTest), validation on. Creating a
// device per test would cost more than most tests.
gpu::Context& context();
// A second context with the compare-and-swap float scatter forced.
gpu::Context& cas_context();

// Fails the current test for every validation message printed since the last check.
void expect_no_validation_messages(gpu::Context& context);

// Fixture for tests that touch the GPU: any validation warning or error fails the test.
class GpuTest : public ::testing::Test {
 protected:
  gpu::Context& ctx() { return context(); }
  void TearDown() override {
    expect_no_validation_messages(context());
    expect_no_validation_messages(cas_context_if_created());
  }

 private:
  static gpu::Context& cas_context_if_created();
};

// A fresh, empty folder for the running test, unique per suite, test and process, since
// CTest runs tests of one executable side by side; removed when the test passes.
std::filesystem::path scratch_directory(const std::string& prefix);

// ../shared/data beside the source tree, or $SLAIM_SHARED_DATA.
std::filesystem::path shared_data();

// The shared data set `name` (a folder under shared_data()) when `marker` exists in it. A
// user's clone has no shared data, so the calling test is skipped with a message saying so,
// unless SLAIM_REQUIRE_SHARED_DATA=1 (set by CI), which fails it instead. Use as
//   const auto folder = test::shared_dataset_or_skip("tum_fr1_xyz_150", "rgb.txt");
//   if (folder.empty()) return;
std::filesystem::path shared_dataset_or_skip(const std::string& name, const std::string& marker);

}  // namespace slaim::test
