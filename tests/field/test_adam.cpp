#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "slaim/field/adam.hpp"
#include "support/gpu_test.hpp"

namespace slaim::field {
namespace {

using slaim::test::GpuTest;

std::vector<float> random_values(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal;
  std::vector<float> v(n);
  for (float& x : v) x = normal(rng);
  return v;
}

const ParameterGroup kDense{"dense"}, kSparse{"sparse"}, kFrozen{"frozen"};

// Groups of a multiple of 4 floats step four an invocation (adam_vec4), others one; zero
// gradients are spread so that a sparse step leaves some of a vec4's entries alone and moves the others.
class AdamSizes : public GpuTest, public ::testing::WithParamInterface<size_t> {};
INSTANTIATE_TEST_SUITE_P(FourAnInvocationAndOne, AdamSizes, ::testing::Values(1000, 1001));

TEST_P(AdamSizes, AdamMatchesHostReferenceAndSkipsFrozenGroups) {
  ParameterStore store(ctx());
  Adam adam(ctx(), store);
  AdamSettings sparse;
  sparse.skip_zero_gradients = true;
  sparse.learning_rate = 3e-2f;
  const size_t n = GetParam();
  auto initial = random_values(n, 1);
  for (ParameterGroup g : {kDense, kSparse, kFrozen}) store.add_group(g, initial);
  adam.add_group(kDense, {});
  adam.add_group(kSparse, sparse);
  adam.add_group(kFrozen, {});
  adam.set_frozen(kFrozen, true);
  std::vector<double> w_dense(initial.begin(), initial.end()), w_sparse = w_dense, m_d(n), v_d(n), m_s(n), v_s(n);
  gpu::Recorder recorder(ctx());
  for (int step = 1; step <= 3; ++step) {
    auto grads = random_values(n, 10 + step);
    // Every third entry is never touched; others skip a step now and then, so a step that
    // moved an untouched entry's moments would show in the steps after.
    for (size_t i = 0; i < n; ++i)
      if (i % 3 == 0 || i % 5 == size_t(step)) grads[i] = 0.0f;
    for (ParameterGroup g : {kDense, kSparse, kFrozen}) store.upload_gradients(g, grads);
    recorder.begin();
    adam.record_step(recorder);
    recorder.submit_and_wait();
    auto host_adam = [&](std::vector<double>& w, std::vector<double>& m, std::vector<double>& v, const AdamSettings& s) {
      for (size_t i = 0; i < n; ++i) {
        if (s.skip_zero_gradients && grads[i] == 0.0f) continue;
        double g = grads[i] + double(s.l2) * w[i];
        m[i] = s.beta1 * m[i] + (1 - s.beta1) * g;
        v[i] = s.beta2 * v[i] + (1 - s.beta2) * g * g;
        double mh = m[i] / (1 - std::pow(double(s.beta1), step)), vh = v[i] / (1 - std::pow(double(s.beta2), step));
        w[i] -= s.learning_rate * mh / (std::sqrt(vh) + s.epsilon);
      }
    };
    host_adam(w_dense, m_d, v_d, {});
    host_adam(w_sparse, m_s, v_s, sparse);
  }
  auto dense = store.download(kDense), sp = store.download(kSparse);
  for (size_t i = 0; i < n; ++i) {
    ASSERT_NEAR(dense[i], w_dense[i], 1e-5 * std::max(1.0, std::abs(w_dense[i]))) << i;
    ASSERT_NEAR(sp[i], w_sparse[i], 1e-5 * std::max(1.0, std::abs(w_sparse[i]))) << i;
    if (i % 3 == 0) ASSERT_EQ(sp[i], initial[i]) << "zero gradient moved a sparse entry";
  }
  EXPECT_EQ(store.download(kFrozen), initial);
  EXPECT_EQ(store.optimiser_steps(kDense), 3u);
  EXPECT_EQ(store.optimiser_steps(kFrozen), 0u);
  // After a reset the next step is a first step again: lr * sign(gradient), whatever came before.
  adam.reset(kDense);
  EXPECT_EQ(store.optimiser_steps(kDense), 0u);
  const auto before = store.download(kDense);
  const auto grads = random_values(n, 20);
  store.upload_gradients(kDense, grads);
  recorder.begin();
  adam.record_step(recorder, kDense);
  recorder.submit_and_wait();
  const auto after = store.download(kDense);
  const double lr = AdamSettings{}.learning_rate;
  for (size_t i = 0; i < n; ++i)
    if (std::abs(grads[i]) > 1e-3f) ASSERT_NEAR(after[i] - before[i], grads[i] > 0 ? -lr : lr, 1e-4 * lr) << i;
}

TEST_F(GpuTest, AdamStepsOnlyTheGroupsItIsGivenAndRejectsBadBlocks) {
  ParameterStore store(ctx());
  Adam adam(ctx(), store);
  auto initial = random_values(12, 2);
  store.add_group(kDense, initial);
  store.add_group(kSparse, initial);
  adam.add_group(kDense, {});
  adam.add_group(kSparse, {});
  store.upload_gradients(kDense, random_values(12, 3));
  store.upload_gradients(kSparse, random_values(12, 3));
  gpu::Recorder recorder(ctx());
  recorder.begin();
  adam.record_step(recorder, kDense);
  recorder.submit_and_wait();
  EXPECT_NE(store.download(kDense), initial);
  EXPECT_EQ(store.download(kSparse), initial);
  EXPECT_EQ(store.optimiser_steps(kSparse), 0u);

  AdamSettings blocks;
  blocks.block = 5;  // 12 floats are not whole blocks of 5
  store.add_group(kFrozen, initial);
  EXPECT_THROW(adam.add_group(kFrozen, blocks), std::invalid_argument);
  EXPECT_THROW(adam.add_group(kDense, {}), std::invalid_argument);
  EXPECT_THROW(adam.set_active_blocks(kDense, {true}), std::invalid_argument);
  EXPECT_THROW(adam.add_group(ParameterGroup{"missing"}, {}), std::invalid_argument);
}

// A group with blocks (the pose offsets' layout: 6 entries a block, the first 3 at
// learning_rate, the others at tail_learning_rate): a step that names a row of entry factors
// scales each entry's rate by its factor; a step without a row, and inactive blocks, do not.
TEST_F(GpuTest, AdamEntryFactorsScaleEachEntryOfABlockByItsRow) {
  ParameterStore store(ctx());
  Adam adam(ctx(), store);
  const ParameterGroup poses{"poses"};
  const auto initial = random_values(18, 4);
  store.add_group(poses, initial);
  AdamSettings blocks;
  blocks.block = 6;
  blocks.split = 3;
  blocks.learning_rate = 1e-3f;
  blocks.tail_learning_rate = 2e-3f;
  blocks.l2 = 0;
  adam.add_group(poses, blocks);
  adam.set_active_blocks(poses, {true, false, true});
  const std::vector<float> rows = {1, 2, 3, 4, 5, 6, 0.5f, 1, 1, 1, 1, 10};
  adam.set_entry_factors(poses, rows);
  std::vector<double> w(initial.begin(), initial.end()), m(18), v(18);
  gpu::Recorder recorder(ctx());
  // Steps with rows 1, 0, none.
  for (int step = 1; step <= 3; ++step) {
    const auto grads = random_values(18, 30 + step);
    store.upload_gradients(poses, grads);
    const uint32_t row = step == 1 ? 1u : 0u;
    recorder.begin();
    if (step < 3)
      adam.record_step(recorder, poses, row);
    else
      adam.record_step(recorder, poses);
    recorder.submit_and_wait();
    for (size_t i = 0; i < 18; ++i) {
      if (i / 6 == 1) continue;
      m[i] = blocks.beta1 * m[i] + (1 - blocks.beta1) * grads[i];
      v[i] = blocks.beta2 * v[i] + (1 - blocks.beta2) * double(grads[i]) * grads[i];
      const double mh = m[i] / (1 - std::pow(double(blocks.beta1), step));
      const double vh = v[i] / (1 - std::pow(double(blocks.beta2), step));
      const double factor = step < 3 ? rows[row * 6 + i % 6] : 1.0;
      const double rate = (i % 6 < 3 ? blocks.learning_rate : blocks.tail_learning_rate) * factor;
      w[i] -= rate * mh / (std::sqrt(vh) + blocks.epsilon);
    }
    const auto got = store.download(poses);
    for (size_t i = 0; i < 18; ++i) ASSERT_NEAR(got[i], w[i], 1e-6 * std::max(1.0, std::abs(w[i]))) << "step " << step << ", entry " << i;
  }
  for (size_t i = 6; i < 12; ++i) EXPECT_EQ(store.download(poses)[i], initial[i]) << "an inactive block moved";
  EXPECT_EQ(store.optimiser_steps(poses), 3u);

  recorder.begin();
  EXPECT_THROW(adam.record_step(recorder, poses, 2), std::invalid_argument) << "two rows were set";
  recorder.end();
  EXPECT_THROW(adam.set_entry_factors(poses, std::vector<float>(7, 1.0f)), std::invalid_argument);
  store.add_group(kDense, initial);
  adam.add_group(kDense, {});
  EXPECT_THROW(adam.set_entry_factors(kDense, rows), std::invalid_argument) << "no blocks";
}

}  // namespace
}  // namespace slaim::field
