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

}  // namespace
}  // namespace slaim::field
