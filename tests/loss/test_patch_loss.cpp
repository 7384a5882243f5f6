// The patch loss's keep-lowest record: a phase's lowest loss and what it was evaluated at.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/primitives.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/loss/patch_loss.hpp"
#include "support/gpu_test.hpp"

namespace slaim::loss {
namespace {

using slaim::test::GpuTest;

// Without a batch the colour and depth sums are zero, so each slot's total is its KL value.
TEST_F(GpuTest, KeepLowestKeepsTheLowestFiniteTotalAndWhatItWasEvaluatedAt) {
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  const std::vector<float> totals{nan, 3.0f, 1.0f, inf, 0.5f, 2.0f, 0.5f};
  const uint32_t slots = static_cast<uint32_t>(totals.size()), count = 6;
  PatchLoss loss(ctx(), LossOptions{}, 16, slots);
  gpu::Buffer kl(ctx(), gpu::kBindingAlignment * slots, "kl per ray");
  for (uint32_t s = 0; s < slots; ++s) kl.upload(&totals[s], 4, gpu::kBindingAlignment * s);
  gpu::Buffer sources(ctx(), gpu::kBindingAlignment * slots, "sources");
  for (uint32_t s = 0; s < slots; ++s) {
    std::vector<float> source(count);
    for (uint32_t j = 0; j < count; ++j) source[j] = 10.0f * s + j;
    sources.upload(source.data(), 4 * count, gpu::kBindingAlignment * s);
  }
  gpu::Buffer kept(ctx(), 4 * (count + 1), "kept");
  gpu::Recorder recorder(ctx());
  recorder.begin();
  for (uint32_t s = 0; s < slots; ++s) {
    loss.record_sums(recorder, kl.range(gpu::kBindingAlignment * s, 4), 1, s);
    loss.record_keep_lowest(recorder, s, sources.range(gpu::kBindingAlignment * s, 4 * count), count, kept, s == 0);
  }
  recorder.submit_and_wait();
  const std::vector<LossValues> values = loss.read_values_of_slots(slots);
  for (uint32_t s = 1; s < slots; ++s) EXPECT_EQ(float(values[s].total()), totals[s]) << "slot " << s;
  // The NaN of the reset slot is replaced by the first finite total, infinity is never kept, and
  // a later equal total does not replace the earlier one.
  const std::vector<float> result = kept.download<float>();
  EXPECT_EQ(result[0], 0.5f);
  for (uint32_t j = 0; j < count; ++j) EXPECT_EQ(result[1 + j], 40.0f + j) << "float " << j;

  // A reset keeps its slot whatever was kept before, and nothing later is lower here.
  recorder.begin();
  loss.record_keep_lowest(recorder, 5, sources.range(gpu::kBindingAlignment * 5, 4 * count), count, kept, true);
  loss.record_keep_lowest(recorder, 1, sources.range(gpu::kBindingAlignment * 1, 4 * count), count, kept, false);
  recorder.submit_and_wait();
  const std::vector<float> after_reset = kept.download<float>();
  EXPECT_EQ(after_reset[0], 2.0f);
  EXPECT_EQ(after_reset[1], 50.0f);

  EXPECT_THROW(loss.record_keep_lowest(recorder, slots, sources.range(0, 24), count, kept, true), std::out_of_range);
  EXPECT_THROW(loss.record_keep_lowest(recorder, 0, sources.range(0, 20), count, kept, true), std::invalid_argument);
  EXPECT_THROW(loss.record_keep_lowest(recorder, 0, sources.range(0, 24), count, kept.range(0, 24), true),
               std::invalid_argument);
  EXPECT_THROW(loss.record_keep_lowest(recorder, 0, sources.range(0, 24), 0, kept, true), std::invalid_argument);
}

}  // namespace
}  // namespace slaim::loss
