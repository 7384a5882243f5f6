#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/context.hpp"
#include "slaim/gpu/recorder.hpp"
#include "support/gpu_test.hpp"

namespace slaim::gpu {
namespace {

using test::GpuTest;

const Recorder::SectionProfile* find_section(const Recorder& recorder, const std::string& name) {
  const auto& sections = recorder.section_profiles();
  auto it = std::find_if(sections.begin(), sections.end(), [&](const auto& s) { return s.section == name; });
  return it == sections.end() ? nullptr : &*it;
}

const Recorder::KernelTime* find_kernel(const Recorder::SectionProfile& section, const std::string& name) {
  auto it = std::find_if(section.kernels.begin(), section.kernels.end(), [&](const auto& k) { return k.kernel == name; });
  return it == section.kernels.end() ? nullptr : &*it;
}

TEST_F(GpuTest, ProfiledSubmissionsAddUpPerSectionAndCommandsPastTheTimestampsAreCounted) {
  if (!ctx().caps().timestamps) GTEST_SKIP() << "the device has no timestamps";
  Buffer buffer(ctx(), 1024, "profiled");
  Recorder recorder(ctx());
  auto record = [&](const char* section, uint32_t fills, uint32_t copies) {
    recorder.set_profile_section(section);
    recorder.begin();
    for (uint32_t i = 0; i < fills; ++i) recorder.fill(buffer.range(0, 512), i);
    for (uint32_t i = 0; i < copies; ++i) recorder.copy(buffer.range(0, 512), buffer.range(512, 512));
    recorder.submit_and_wait();
  };
  record("not profiled", 1, 0);
  recorder.set_profiling(true);
  record("a", 3, 2);
  record("b", 1, 0);
  record("a", 2, 1);
  // The last command that gets a timestamp, then three that do not.
  const uint32_t timed = Recorder::kProfilingTimestamps - 1;
  record("full", timed + 3, 0);
  recorder.set_profiling(false);
  record("b", 4, 0);

  EXPECT_EQ(find_section(recorder, "not profiled"), nullptr);
  ASSERT_EQ(recorder.section_profiles().size(), 3u);
  const auto* a = find_section(recorder, "a");
  const auto* b = find_section(recorder, "b");
  const auto* full = find_section(recorder, "full");
  ASSERT_TRUE(a && b && full);
  EXPECT_EQ(a->submissions, 2u);
  EXPECT_EQ(b->submissions, 1u);
  ASSERT_TRUE(find_kernel(*a, "fill") && find_kernel(*a, "copy"));
  EXPECT_EQ(find_kernel(*a, "fill")->dispatches, 5u);
  EXPECT_EQ(find_kernel(*a, "copy")->dispatches, 3u);
  EXPECT_GE(find_kernel(*a, "fill")->ms, 0.0);
  ASSERT_TRUE(find_kernel(*b, "fill"));
  EXPECT_EQ(find_kernel(*b, "fill")->dispatches, 1u);
  EXPECT_EQ(find_kernel(*b, "copy"), nullptr);
  EXPECT_EQ(a->untimed_commands, 0u);
  ASSERT_TRUE(find_kernel(*full, "fill"));
  EXPECT_EQ(find_kernel(*full, "fill")->dispatches, timed);
  EXPECT_EQ(full->untimed_commands, 3u);
}

}  // namespace
}  // namespace slaim::gpu
