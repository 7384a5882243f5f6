// Frames after the first that cannot be tracked (too little depth, or tracking that makes the
// loss worse) are reported lost; too many in a row stop the system, naming the settings.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "slam_test_support.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/slam/system.hpp"
#include "support/gpu_test.hpp"

namespace slaim::slam {
namespace {

using ::slaim::test::GpuTest;

io::SyntheticScene tiny_scene() { return test::synthetic_room(32, 24, 8); }

using test::tiny_options;

Frame without_depth(Frame frame) {
  std::fill(frame.depth.begin(), frame.depth.end(), 0.0f);
  return frame;
}

TEST_F(GpuTest, FramesWithoutDepthAreLostAndStopTheSystemAfterTheLimit) {
  const io::SyntheticScene scene = tiny_scene();
  SlamOptions options = tiny_options();
  options.tracking.max_lost_frames = 3;
  System system(ctx(), options);
  EXPECT_EQ(system.process(scene.render(0)).state, TrackingState::tracking);
  for (uint32_t i = 1; i < 3; ++i) {
    const FrameResult result = system.process(without_depth(scene.render(i)));
    EXPECT_EQ(result.state, TrackingState::lost);
    EXPECT_EQ(result.lost_reason, LostReason::too_little_depth);
    EXPECT_EQ(result.valid_depth_fraction, 0.0);
    EXPECT_FALSE(result.keyframe) << "a frame without depth must not become a keyframe";
    EXPECT_FALSE(result.mapped);
    EXPECT_EQ(system.lost_in_a_row(), i);
  }
  try {
    system.process(without_depth(scene.render(3)));
    ADD_FAILURE() << "the third lost frame in a row did not stop the system";
  } catch (const TrackingLost& e) {
    const std::string message = e.what();
    for (const char* part : {"3 frames in a row", "tracking.max_lost_frames", "tracking.min_depth_fraction", "0.00 %"})
      EXPECT_NE(message.find(part), std::string::npos) << part << " not in: " << message;
  }
  EXPECT_EQ(system.lost_frames(), (std::vector<uint32_t>{1, 2, 3}));
  EXPECT_EQ(system.trajectory().size(), 4u);  // the frame that reached the limit was processed
  EXPECT_EQ(system.map()->keyframes().size(), 1u);
}

TEST_F(GpuTest, TrackingRecoversWhenDepthReturnsAndZeroNeverStops) {
  const io::SyntheticScene scene = tiny_scene();
  SlamOptions options = tiny_options();
  options.tracking.max_lost_frames = 0;
  System system(ctx(), options);
  system.process(scene.render(0));
  for (uint32_t i = 1; i <= 4; ++i) EXPECT_EQ(system.process(without_depth(scene.render(i))).state, TrackingState::lost);
  const FrameResult back = system.process(scene.render(5));
  EXPECT_EQ(back.state, TrackingState::tracking) << "loss " << back.same_rays_loss_before << " -> " << back.same_rays_loss_after;
  EXPECT_EQ(system.lost_in_a_row(), 0u);
  EXPECT_EQ(system.lost_frames(), (std::vector<uint32_t>{1, 2, 3, 4}));
}

TEST(TrackingResult, AFrameIsLostOnlyWhenItsLossRoseBeyondTheAllowance) {
  Tracker::Result result;
  EXPECT_FALSE(result.loss_rose(0.1)) << "nothing compared: nothing to judge";
  loss::LossValues before, after;
  before.rgb = 10.0;
  after.rgb = 10.9;
  result.same_rays.emplace(before, after);
  EXPECT_FALSE(result.loss_rose(0.1)) << "a rise within the allowance is the noise of a converged pose";
  result.same_rays->second.rgb = 11.2;
  EXPECT_TRUE(result.loss_rose(0.1));
  result.same_rays->second.rgb = 4.0;
  EXPECT_FALSE(result.loss_rose(0.0));
}

TEST_F(GpuTest, APoseTrackingCannotMoveIsNotLost) {
  // Tracking that cannot move the pose leaves the loss where it was; an earlier rule counted a
  // loss that does not fall as lost, which marked converged frames of real runs lost.
  const io::SyntheticScene scene = tiny_scene();
  SlamOptions options = tiny_options();
  options.tracking.rotation_learning_rate = 0.0;
  options.tracking.translation_learning_rate = 0.0;
  System system(ctx(), options);
  system.process(scene.render(0));
  const FrameResult standing = system.process(scene.render(1));
  EXPECT_EQ(standing.state, TrackingState::tracking);
  EXPECT_GT(standing.same_rays_loss_before, 0.0);
  EXPECT_NEAR(standing.same_rays_loss_after, standing.same_rays_loss_before, 1e-6 * standing.same_rays_loss_before);
}

TEST_F(GpuTest, AnEasySequenceLosesNoFrame) {
  const io::SyntheticScene scene = tiny_scene();
  System system(ctx(), tiny_options());
  for (uint32_t i = 0; i < 6; ++i) {
    const FrameResult result = system.process(scene.render(i));
    EXPECT_EQ(result.state, TrackingState::tracking)
        << "frame " << i << ": " << to_string(result.lost_reason) << ", loss " << result.same_rays_loss_before << " -> "
        << result.same_rays_loss_after;
    if (i > 0) EXPECT_LT(result.same_rays_loss_after, result.same_rays_loss_before);
  }
  EXPECT_TRUE(system.lost_frames().empty());
}

}  // namespace
}  // namespace slaim::slam
