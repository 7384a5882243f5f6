#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "slaim/slam/map.hpp"
#include "support/gpu_test.hpp"

namespace slaim::slam {
namespace {

using slaim::test::GpuTest;

// The device Adam with the pose settings against Adam in double on the host, as the poses
// were stepped before: slots of 6 (rotation, translation) at their own rates, inactive slots
// fixed, an active entry with a zero gradient still moved by its moments.
TEST_F(GpuTest, PoseAdamMatchesHostAdamPerSlotAndKeepsInactiveSlots) {
  const double rotation_lr = 1e-3, translation_lr = 1e-2;
  const size_t slots = 3, n = 6 * slots;
  const std::vector<bool> active = {true, false, true};
  // The settings' epsilon, and one at the gradients' size (tracking.adam_epsilon), where it
  // shrinks the steps.
  for (double epsilon : {double(pose_adam_settings(rotation_lr, translation_lr).epsilon), 1e-2}) {
    SCOPED_TRACE("epsilon " + std::to_string(epsilon));
    field::ParameterStore store(ctx());
    field::Adam adam(ctx(), store);
    store.add_group(kPoseOffsets, std::vector<float>(n, 0.0f));
    adam.add_group(kPoseOffsets, pose_adam_settings(rotation_lr, translation_lr));
    adam.set_epsilon(kPoseOffsets, static_cast<float>(epsilon));
    adam.set_active_blocks(kPoseOffsets, active);

    std::vector<double> w(n, 0.0), m(n, 0.0), v(n, 0.0);
    std::mt19937 rng(5);
    std::normal_distribution<float> normal;
    gpu::Recorder recorder(ctx());
    const int steps = 5;
    for (int step = 1; step <= steps; ++step) {
      std::vector<float> gradients(n);
      for (float& g : gradients) g = 1e-2f * normal(rng);
      if (step == 3) gradients[6 * 2 + 4] = 0.0f;
      store.upload_gradients(kPoseOffsets, gradients);
      recorder.begin();
      adam.record_step(recorder, kPoseOffsets);
      recorder.submit_and_wait();
      const double c1 = 1 - std::pow(0.9, step), c2 = 1 - std::pow(0.999, step);
      for (size_t i = 0; i < n; ++i) {
        if (!active[i / 6]) continue;
        const double g = gradients[i];
        m[i] = 0.9 * m[i] + 0.1 * g;
        v[i] = 0.999 * v[i] + 0.001 * g * g;
        const double lr = i % 6 < 3 ? rotation_lr : translation_lr;
        w[i] -= lr * (m[i] / c1) / (std::sqrt(v[i] / c2) + epsilon);
      }
    }
    const std::vector<float> device = store.download(kPoseOffsets);
    for (size_t i = 0; i < n; ++i) {
      if (!active[i / 6]) {
        ASSERT_EQ(device[i], 0.0f) << "inactive slot moved at " << i;
        continue;
      }
      const double lr = i % 6 < 3 ? rotation_lr : translation_lr;
      ASSERT_NE(w[i], 0.0) << i;
      ASSERT_NEAR(device[i], w[i], 1e-6 * std::max(std::abs(w[i]), lr)) << i;
    }
    EXPECT_EQ(store.optimiser_steps(kPoseOffsets), uint64_t(steps));
  }
}

}  // namespace
}  // namespace slaim::slam
