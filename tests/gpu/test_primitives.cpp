#include <gtest/gtest.h>

#include <cstring>
#include <numeric>
#include <random>

#include "slaim/gpu/primitives.hpp"
#include "support/gpu_test.hpp"

namespace slaim::gpu {
namespace {

using test::GpuTest;

float gpu_sum(Context& context, const Buffer& values, uint32_t count) {
  Buffer result(context, sizeof(float), "sum");
  Buffer scratch(context, Primitives::reduce_scratch_bytes(count), "reduce scratch");
  Primitives primitives(context);
  Recorder recorder(context);
  recorder.begin();
  primitives.reduce_sum(recorder, values, count, result, scratch);
  recorder.submit_and_wait();
  return result.download<float>()[0];
}

TEST_F(GpuTest, ReduceSumOfTenMillionIsAccurateAndBitIdentical) {
  const uint32_t count = 10'000'000;
  std::vector<float> host(count);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> uniform(-1.0f, 2.0f);
  for (float& v : host) v = uniform(rng);
  double reference = std::accumulate(host.begin(), host.end(), 0.0);
  Buffer values(ctx(), count * sizeof(float), "values");
  values.upload(host);
  float first = gpu_sum(ctx(), values, count);
  EXPECT_NEAR(first, reference, 1e-5 * std::abs(reference));
  for (int run = 0; run < 2; ++run) {
    float again = gpu_sum(ctx(), values, count);
    uint32_t a, b;
    std::memcpy(&a, &first, 4);
    std::memcpy(&b, &again, 4);
    EXPECT_EQ(a, b) << "reduction must be deterministic";
  }
}

TEST_F(GpuTest, ReduceSumSmallAndOddCounts) {
  for (uint32_t count : {1u, 3u, 255u, 4096u, 4097u, 100000u}) {
    std::vector<float> host(count);
    for (uint32_t i = 0; i < count; ++i) host[i] = float(i % 17) * 0.25f;
    Buffer values(ctx(), count * sizeof(float), "values");
    values.upload(host);
    double reference = std::accumulate(host.begin(), host.end(), 0.0);
    EXPECT_NEAR(gpu_sum(ctx(), values, count), reference, 1e-6 * std::max(1.0, reference)) << count;
  }
}

std::vector<uint32_t> gpu_scan(Context& context, const std::vector<uint32_t>& host) {
  uint32_t count = static_cast<uint32_t>(host.size());
  Buffer input(context, count * 4, "scan input"), output(context, count * 4, "scan output");
  Buffer scratch(context, Primitives::scan_scratch_bytes(count), "scan scratch");
  input.upload(host);
  Primitives primitives(context);
  Recorder recorder(context);
  recorder.begin();
  primitives.exclusive_scan(recorder, input, output, count, scratch);
  recorder.submit_and_wait();
  return output.download<uint32_t>();
}

std::vector<uint32_t> reference_scan(const std::vector<uint32_t>& host) {
  std::vector<uint32_t> out(host.size());
  uint32_t running = 0;
  for (size_t i = 0; i < host.size(); ++i) {
    out[i] = running;
    running += host[i];
  }
  return out;
}

TEST_F(GpuTest, ExclusiveScanOfAMillion) {
  std::vector<uint32_t> host(1'000'000);
  std::mt19937 rng(3);
  for (auto& v : host) v = rng() % 64;
  EXPECT_EQ(gpu_scan(ctx(), host), reference_scan(host));
}

TEST_F(GpuTest, ExclusiveScanAcrossThreeLevelsAndEdgeSizes) {
  for (uint32_t count : {1u, 5u, 1024u, 1025u, 1024u * 1024u + 7u}) {
    std::vector<uint32_t> host(count);
    for (uint32_t i = 0; i < count; ++i) host[i] = (i * 2654435761u) >> 28;
    EXPECT_EQ(gpu_scan(ctx(), host), reference_scan(host)) << count;
  }
}

std::vector<float> gpu_scatter(Context& context, const std::vector<float>& values, const std::vector<uint32_t>& targets,
                               uint32_t bins) {
  uint32_t count = static_cast<uint32_t>(values.size());
  Buffer v(context, count * 4, "values"), t(context, count * 4, "targets"), acc(context, bins * 4, "accumulators");
  v.upload(values);
  t.upload(targets);
  Primitives primitives(context);
  Recorder recorder(context);
  recorder.begin();
  recorder.fill(acc, 0);
  primitives.scatter_add(recorder, v, t, acc, count);
  recorder.submit_and_wait();
  return acc.download<float>();
}

TEST_F(GpuTest, FloatScatterNativeAndCompareAndSwapAgree) {
  const uint32_t count = 200'000, bins = 97;
  std::vector<float> values(count);
  std::vector<uint32_t> targets(count);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  for (uint32_t i = 0; i < count; ++i) {
    values[i] = uniform(rng);
    targets[i] = rng() % bins;
  }
  std::vector<double> reference(bins, 0.0);
  for (uint32_t i = 0; i < count; ++i) reference[targets[i]] += values[i];

  ASSERT_FALSE(test::cas_context().native_float_atomics());
  std::vector<float> cas = gpu_scatter(test::cas_context(), values, targets, bins);
  std::vector<float> native = gpu_scatter(ctx(), values, targets, bins);
  if (!ctx().native_float_atomics()) GTEST_LOG_(INFO) << "device lacks float atomics: both runs use compare-and-swap";
  for (uint32_t b = 0; b < bins; ++b) {
    // Float sums in a different order differ by rounding: about count/bins additions each.
    EXPECT_NEAR(cas[b], reference[b], 1e-4 * reference[b]) << b;
    EXPECT_NEAR(native[b], reference[b], 1e-4 * reference[b]) << b;
  }
}

TEST_F(GpuTest, FloatScatterIsExactOnRepresentableSums) {
  // Quarter values sum exactly in float, so both paths must agree bit for bit.
  const uint32_t count = 50'000, bins = 13;
  std::vector<float> values(count);
  std::vector<uint32_t> targets(count);
  for (uint32_t i = 0; i < count; ++i) {
    values[i] = float(i % 5) * 0.25f;
    targets[i] = (i * 7) % bins;
  }
  EXPECT_EQ(gpu_scatter(test::cas_context(), values, targets, bins), gpu_scatter(ctx(), values, targets, bins));
}

TEST_F(GpuTest, IndirectDispatchConsumesACountWrittenOnTheDevice) {
  // The count comes from a scan on the device: 3000 ones scanned, plus the last element.
  const uint32_t count = 3000;
  Buffer ones(ctx(), count * 4, "ones"), scanned(ctx(), count * 4, "scanned");
  Buffer scratch(ctx(), Primitives::scan_scratch_bytes(count), "scratch");
  Buffer args(ctx(), 16, "args"), sequence(ctx(), 4096 * 4, "sequence");
  ones.upload(std::vector<uint32_t>(count, 1u));
  Primitives primitives(ctx());
  Recorder recorder(ctx());
  recorder.begin();
  recorder.fill(sequence, 0xffffffffu);
  primitives.exclusive_scan(recorder, ones, scanned, count, scratch);
  primitives.dispatch_args(recorder, scanned, count - 1, Primitives::kSequenceGroupSize, args);
  primitives.fill_sequence_indirect(recorder, scanned, count - 1, 100, sequence, args);
  recorder.submit_and_wait();
  auto groups = args.download<uint32_t>(0, 3);
  EXPECT_EQ(groups[0], (count - 1 + Primitives::kSequenceGroupSize - 1) / Primitives::kSequenceGroupSize);
  EXPECT_EQ(groups[1], 1u);
  auto out = sequence.download<uint32_t>();
  for (uint32_t i = 0; i < count - 1; ++i) ASSERT_EQ(out[i], 100 + i) << i;
  EXPECT_EQ(out[count - 1], 0xffffffffu) << "nothing past the device-side count is written";
}

TEST_F(GpuTest, DispatchFoldsLargeGroupCounts) {
  Recorder recorder(ctx());
  auto [x, y] = recorder.fold_groups(200000);
  EXPECT_LE(x, ctx().caps().max_workgroup_count[0]);
  EXPECT_GE(uint64_t(x) * y, 200000u);
  // 70000 groups of 64 exceed 65535 along x: every item must still run exactly once.
  const uint32_t count = 70000u * 64u;
  std::vector<uint32_t> identity(count);
  std::iota(identity.begin(), identity.end(), 0u);
  std::vector<float> counts = gpu_scatter(ctx(), std::vector<float>(count, 1.0f), identity, count);
  for (uint32_t i = 0; i < count; ++i) ASSERT_EQ(counts[i], 1.0f) << i;
}

}  // namespace
}  // namespace slaim::gpu
