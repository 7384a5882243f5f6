// Tracking apart from mapping (System::track with mapping.asynchronous): the poses come back
// after tracking, mapping runs on the worker thread, and the trajectory stays within a bound;
// pending work, resets, destruction and the worker's errors are handled.
#include <gtest/gtest.h>

#include <string>

#include "slam_test_support.hpp"
#include "slaim/eval/ate.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/slam/system.hpp"
#include "support/gpu_test.hpp"

namespace slaim::slam {
namespace {

using slaim::test::GpuTest;

// The shared tiny settings, mapped on the worker thread, with a shorter start.
SlamOptions asynchronous_options() {
  SlamOptions options = test::tiny_options();
  options.tracking.iterations = 2;
  options.mapping.first_frame_iterations = 10;
  options.mapping.asynchronous = true;
  return options;
}

TEST_F(GpuTest, AsynchronousMappingTracksTheTinyRoomWithinTheBound) {
  SlamOptions options = test::read_options(io::Config::load(test::configs_folder() / "ci.yaml"));
  options.mapping.asynchronous = true;
  const uint32_t frames = 9;
  const io::SyntheticScene scene = test::synthetic_room(80, 60, frames);
  System system(ctx(), options);
  std::vector<FrameResult> mapped;
  for (uint32_t i = 0; i < frames; ++i) {
    const FrameResult result = system.track(scene.render(i));
    EXPECT_EQ(result.keyframe, i % options.mapping.keyframe_interval == 0) << "frame " << i;
    if (i > 0) {
      EXPECT_EQ(result.mapping_seconds, 0.0) << "frame " << i << " was mapped before track() returned";
    }
    for (FrameResult& r : system.take_mapped_results()) mapped.push_back(r);
  }
  system.wait_until_mapped();
  EXPECT_EQ(system.frames_awaiting_mapping(), 0u);
  for (FrameResult& r : system.take_mapped_results()) mapped.push_back(r);
  // Every frame but the first one (mapped inside track()) on the mapping interval comes back mapped, in order.
  std::vector<uint32_t> indices;
  for (const FrameResult& r : mapped) {
    indices.push_back(r.index);
    EXPECT_GT(r.global_ba.iterations, 0u) << "frame " << r.index;
    EXPECT_GT(r.mapping_seconds, 0.0);
  }
  EXPECT_EQ(indices, (std::vector<uint32_t>{4, 8}));
  ASSERT_EQ(system.map()->keyframes().size(), 3u);
  const auto poses = system.trajectory();
  ASSERT_EQ(poses.size(), frames);
  EXPECT_TRUE(poses[4].keyframe && poses[8].keyframe);
  const eval::AteResult ate = eval::absolute_trajectory_error(test::estimate_of(system), scene.trajectory());
  std::printf("synthetic tiny, asynchronous mapping: ATE RMSE %.3f cm\n", ate.translation.rmse * 100);
  EXPECT_LT(ate.translation.rmse, 0.015);
}

TEST_F(GpuTest, PendingMappingIsDroppedByResetAndByDestruction) {
  SlamOptions options = asynchronous_options();
  options.mapping.keyframe_interval = 1;
  options.mapping.queue_length = 8;  // nothing makes track() wait: the work piles up
  const io::SyntheticScene scene = test::synthetic_room(32, 24, 5);
  {
    System system(ctx(), options);
    for (uint32_t i = 0; i < 4; ++i) system.track(scene.render(i));
    // Destroyed with frames queued: the frame being mapped finishes, the rest is dropped.
  }
  System system(ctx(), options);
  for (uint32_t i = 0; i < 3; ++i) system.track(scene.render(i));
  system.reset();
  EXPECT_EQ(system.frames_awaiting_mapping(), 0u);
  EXPECT_EQ(system.map(), nullptr);
  EXPECT_TRUE(system.trajectory().empty());
  // A new map after the reset, mapped to the end.
  for (uint32_t i = 2; i < 5; ++i) system.track(scene.render(i));
  system.wait_until_mapped();
  EXPECT_EQ(system.map()->keyframes().size(), 3u);
  const auto poses = system.trajectory();
  ASSERT_EQ(poses.size(), 3u);
  EXPECT_TRUE(poses[0].pose.isApprox(scene.pose(2), 1e-9));
  // process() after track() maps what is queued first, then its own frame.
  system.track(scene.render(0));
  const FrameResult sequential = system.process(scene.render(1));
  EXPECT_TRUE(sequential.keyframe && sequential.mapping_seconds > 0);
  EXPECT_EQ(system.map()->keyframes().size(), 5u);
}

TEST_F(GpuTest, AnErrorOfTheWorkerIsRethrownByTheNextCalls) {
  SlamOptions options = asynchronous_options();
  options.mapping.keyframe_interval = 1;
  options.mapping.max_keyframes = 2;  // the third keyframe is one too many
  const io::SyntheticScene scene = test::synthetic_room(32, 24, 4);
  System system(ctx(), options);
  for (uint32_t i = 0; i < 3; ++i) system.track(scene.render(i));
  for (int call = 0; call < 2; ++call) {
    try {
      call == 0 ? system.wait_until_mapped() : (void)system.track(scene.render(3));
      ADD_FAILURE() << "the worker's error was not rethrown (call " << call << ")";
    } catch (const std::runtime_error& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find("mapping frame 2"), std::string::npos) << message;
      EXPECT_NE(message.find("mapping.max_keyframes"), std::string::npos) << message;
    }
  }
  EXPECT_EQ(system.trajectory().size(), 3u) << "the frames tracked before the error keep their poses";
  system.reset();
  EXPECT_NO_THROW(system.track(scene.render(0)));
}

}  // namespace
}  // namespace slaim::slam
