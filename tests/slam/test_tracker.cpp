// Tracking's keep_best_pose (the authors' code): the pose returned is the finest level's
// lowest-loss one, and keeping it leaves the optimisation's path as it was. revert_worse_stages:
// a coarse stage that ends worse on its first rays hands its start pose to the next stage.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "slam_test_support.hpp"
#include "slaim/loss/device_pyramid.hpp"
#include "slaim/slam/tracker.hpp"
#include "support/gpu_test.hpp"

namespace slaim::slam {
namespace {

using ::slaim::test::GpuTest;

// One tracking phase with `tracking` against the map, and the losses of its first n slots.
struct TrackedPhase {
  Tracker::Result result;
  std::vector<loss::LossValues> losses;
};
TrackedPhase track_phase(Map& map, const TrackingOptions& tracking, const loss::DevicePyramid& pyramid, const Frame& frame,
                const Eigen::Isometry3d& start, uint32_t phase, uint32_t n) {
  Tracker tracker(map, tracking);
  TrackedPhase run;
  run.result = tracker.track(pyramid, frame.intrinsics, start, phase);
  run.losses = map.renderer().read_losses_of_slots(n);
  return run;
}

// A map fitted to the synthetic room's first frame, and its third frame with a pyramid of
// `levels` levels above the finest to track against.
struct MappedRoom {
  MappedRoom(gpu::Context& context, const SlamOptions& options, uint32_t levels)
      : scene(test::synthetic_room(32, 24, 4)), system(context, options), frame(scene.render(2)) {
    system.process(scene.render(0));
    pyramid = loss::DevicePyramid::built(context, frame, levels);
  }
  Map& map() { return *system.map(); }
  io::SyntheticScene scene;
  System system;
  Frame frame;
  std::unique_ptr<loss::DevicePyramid> pyramid;
};

TEST_F(GpuTest, KeepingTheBestPoseReturnsTheFinestLevelsLowestLossPoseOnAnUnchangedPath) {
  SlamOptions options = test::tiny_options();
  options.tracking.iterations = 8;
  options.tracking.pyramid_level = 1;  // 4 iterations at level 1, then 4 at level 0
  options.tracking.rays = 256;
  options.tracking.translation_learning_rate = 0.01;  // steps large enough to overshoot
  MappedRoom room(ctx(), options, 2);
  Map& map = room.map();
  const Frame& frame = room.frame;
  const auto& pyramid = room.pyramid;
  Eigen::Isometry3d initial = *frame.ground_truth;
  initial.translation() += Eigen::Vector3d(0.03, -0.02, 0.01);
  const uint32_t n = 8, finest_first = 4, phase = 7;

  auto track = [&](const Eigen::Isometry3d& start, bool keep, double learning_rate_scale) {
    TrackingOptions t = options.tracking;
    t.keep_best_pose = keep;
    t.translation_learning_rate *= learning_rate_scale;
    t.rotation_learning_rate *= learning_rate_scale;
    return track_phase(map, t, *pyramid, frame, start, phase, n);
  };
  const TrackedPhase plain = track(initial, false, 1.0);
  const TrackedPhase kept = track(initial, true, 1.0);
  ASSERT_FALSE(plain.result.kept_loss.has_value());
  ASSERT_TRUE(kept.result.kept_loss.has_value());

  // Every iteration before the last saw the same pose and rays: keeping changes nothing there.
  for (uint32_t i = 0; i + 1 < n; ++i)
    EXPECT_NEAR(kept.losses[i].total(), plain.losses[i].total(), 1e-6 * plain.losses[i].total()) << "iteration " << i;
  double lowest = kept.losses[finest_first].total();
  for (uint32_t i = finest_first; i + 1 < n; ++i) lowest = std::min(lowest, kept.losses[i].total());
  EXPECT_NEAR(*kept.result.kept_loss, lowest, 1e-6 * lowest);

  // The last iteration evaluated the kept pose on the finest level's first rays; the pose
  // returned is that pose: tracked from it without moving, those rays give the same loss.
  ASSERT_TRUE(kept.result.same_rays.has_value());
  const TrackedPhase check = track(kept.result.pose, false, 0.0);
  EXPECT_NEAR(check.losses[finest_first].total(), kept.result.same_rays->second.total(),
              1e-4 * kept.result.same_rays->second.total());
  EXPECT_TRUE(kept.result.pose.matrix().allFinite());
}

TEST_F(GpuTest, ACoarseStageThatEndsWorseOnItsFirstRaysHandsOnItsStartPose) {
  SlamOptions options = test::tiny_options();
  options.tracking.pyramid_level = 1;
  options.tracking.rays = 256;
  options.tracking.schedule.iterations = {4, 4};  // level 1, then level 0
  MappedRoom room(ctx(), options, 2);
  Map& map = room.map();
  const Frame& frame = room.frame;
  const auto& pyramid = room.pyramid;
  const Eigen::Isometry3d truth = *frame.ground_truth;
  Eigen::Isometry3d offset = truth;
  offset.translation() += Eigen::Vector3d(0.03, -0.02, 0.01);
  const uint32_t n = 8, finest_first = 4, phase = 3;

  // `coarse_rate`: the level-1 stage's learning rates; the finest stage's stay 0.005.
  auto track = [&](const Eigen::Isometry3d& start, bool revert, double coarse_rate) {
    TrackingOptions t = options.tracking;
    t.revert_worse_stages = revert;
    t.translation_learning_rate = t.rotation_learning_rate = 0.005;
    t.schedule.translation_learning_rate_scale = t.schedule.rotation_learning_rate_scale = {coarse_rate / 0.005, 1.0};
    return track_phase(map, t, *pyramid, frame, start, phase, n);
  };

  // Gradient ascent (a negative learning rate) makes the coarse stage worse: the finest stage
  // then starts from the stage's start, as it does when the coarse stage never moves.
  const TrackedPhase reverted = track(truth, true, -0.005);
  ASSERT_EQ(reverted.result.stage_checks.size(), 1u);
  const auto& [worse_start, worse_end] = reverted.result.stage_checks.front();
  ASSERT_GT(worse_end.total(), worse_start.total()) << "the ascent must make the stage worse for this test";
  const TrackedPhase unmoved = track(truth, false, 0.0);
  EXPECT_TRUE(unmoved.result.stage_checks.empty());
  EXPECT_NEAR(worse_start.total(), unmoved.losses[0].total(), 1e-6 * unmoved.losses[0].total());
  EXPECT_NEAR(reverted.losses[finest_first].total(), unmoved.losses[finest_first].total(),
              1e-5 * unmoved.losses[finest_first].total())
      << "the finest stage starts from the coarse stage's start pose";

  // Started off the truth, steps of 1 cm improve the coarse stage: its end pose goes on, and the
  // iterations are those of a run without the check.
  const TrackedPhase improved = track(offset, true, 0.01);
  const TrackedPhase plain = track(offset, false, 0.01);
  ASSERT_EQ(improved.result.stage_checks.size(), 1u);
  const auto& [better_start, better_end] = improved.result.stage_checks.front();
  ASSERT_LT(better_end.total(), better_start.total()) << "the coarse stage must improve for this test";
  for (uint32_t i = 0; i <= finest_first; ++i)
    EXPECT_NEAR(improved.losses[i].total(), plain.losses[i].total(), 1e-5 * plain.losses[i].total())
        << "iteration " << i;
  EXPECT_TRUE(improved.result.pose.matrix().allFinite());
}

// tracking.adam_epsilon reaches the pose steps: far above the gradients it holds the pose where
// it started, while the default moves it.
TEST_F(GpuTest, AnAdamEpsilonFarAboveThePoseGradientsHoldsThePose) {
  SlamOptions options = test::tiny_options();
  options.tracking.pyramid_level = 0;
  options.tracking.iterations = 4;
  options.tracking.rays = 256;
  MappedRoom room(ctx(), options, 0);
  Map& map = room.map();
  const Frame& frame = room.frame;
  const auto& pyramid = room.pyramid;
  Eigen::Isometry3d start = *frame.ground_truth;
  start.translation() += Eigen::Vector3d(0.02, -0.01, 0.01);

  auto moved = [&](double epsilon) {
    TrackingOptions t = options.tracking;
    t.adam_epsilon = epsilon;
    const Eigen::Isometry3d pose = track_phase(map, t, *pyramid, frame, start, 5, 4).result.pose;
    return (pose.translation() - start.translation()).norm() + Eigen::AngleAxisd(pose.linear() * start.linear().transpose()).angle();
  };
  EXPECT_GT(moved(options.tracking.adam_epsilon), 1e-3);
  EXPECT_LT(moved(1e30), 1e-6);
}

// tracking.reach_margin: an expected correction beyond what the configured rates reach raises
// them, and the raised phase gets further towards the truth than the plain one.
TEST_F(GpuTest, AnExpectedCorrectionBeyondTheReachRaisesTheRatesAndReachesFurther) {
  SlamOptions options = test::tiny_options();
  options.coarse_to_fine = CoarseToFine::none;
  options.tracking.iterations = 8;
  options.tracking.rays = 256;
  options.tracking.translation_learning_rate = options.tracking.rotation_learning_rate = 1e-3;  // 8 mm in 8 steps
  options.tracking.reach_margin = 1.0;
  MappedRoom room(ctx(), options, 2);
  Map& map = room.map();
  const Frame& frame = room.frame;
  const auto& pyramid = room.pyramid;
  const Eigen::Isometry3d truth = *frame.ground_truth;
  Eigen::Isometry3d initial = truth;
  initial.translation().x() += 0.04;
  const uint32_t phase = 5;

  Tracker tracker(map, options.tracking);
  const Tracker::Result plain = tracker.track(*pyramid, frame.intrinsics, initial, phase);
  const Tracker::Result raised = tracker.track(*pyramid, frame.intrinsics, initial, phase, nullptr, {0.0, 0.04});
  EXPECT_DOUBLE_EQ(plain.reach_boost.translation, 1.0);
  EXPECT_NEAR(raised.reach_boost.translation, 1.0 + (0.04 - 0.008) / 0.004, 1e-9);
  EXPECT_DOUBLE_EQ(raised.reach_boost.rotation, 1.0);

  // The correction is the largest coordinate of the offset the phase ended at.
  const Eigen::Vector3d moved = plain.pose.translation() - initial.translation();
  EXPECT_NEAR(plain.correction.translation, moved.cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LE(plain.correction.translation, 0.0085) << "eight steps of about 1 mm at most";
  // Adam moves every coordinate by about its learning rate a step, the raised ones too, so the
  // phase reaches as far as it was asked to and no further; x, where the whole offset is, gets
  // there.
  EXPECT_GT(raised.correction.translation, 2 * plain.correction.translation);
  EXPECT_LE(raised.correction.translation, 0.04 * 1.05);
  const double plain_error = std::abs(plain.pose.translation().x() - truth.translation().x());
  const double raised_error = std::abs(raised.pose.translation().x() - truth.translation().x());
  EXPECT_GT(plain_error, 0.03);
  EXPECT_LT(raised_error, 0.25 * plain_error) << plain_error << " -> " << raised_error;
}

}  // namespace
}  // namespace slaim::slam
