// The whole system on small sequences: the synthetic room and the first frames of the shared
// TUM fr1/xyz subset, with bounds on the trajectory error (sized for lavapipe on two cores).
#include <gtest/gtest.h>

#include <cstdio>

#include "slam_test_support.hpp"
#include "slaim/eval/ate.hpp"
#include "slaim/eval/marching_cubes.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/slam/field_query.hpp"
#include "slaim/slam/system.hpp"
#include "support/gpu_test.hpp"

namespace slaim::slam {
namespace {

using slaim::test::GpuTest;

// The synthetic room at 80x60, small enough for the suite on lavapipe.
io::SyntheticSceneOptions tiny_scene_options(uint32_t frames) {
  io::SyntheticSceneOptions options;
  options.width = 80;
  options.height = 60;
  options.frames = frames;
  return options;
}

// configs/ci.yaml, the settings CI runs with.
SlamOptions ci_options() { return test::read_options(io::Config::load(test::configs_folder() / "ci.yaml")); }

TEST_F(GpuTest, TinySyntheticSequenceTracksWithinACentimetre) {
  const SlamOptions options = ci_options();
  const io::SyntheticSceneOptions scene_options = tiny_scene_options(12);
  const io::SyntheticScene scene(scene_options);
  System system(ctx(), options);
  double tracking = 0, mapping = 0;
  for (uint32_t i = 0; i < scene_options.frames; ++i) {
    const FrameResult result = system.process(scene.render(i));
    EXPECT_EQ(result.keyframe, i % options.mapping.keyframe_interval == 0);
    tracking += result.tracking_seconds;
    mapping += result.mapping_seconds;
    if (i == 0) EXPECT_LT(result.global_ba.last.total(), result.global_ba.first.total());
  }
  const auto poses = system.trajectory();
  ASSERT_EQ(poses.size(), scene_options.frames);
  EXPECT_TRUE(poses[0].pose.isApprox(scene.pose(0), 1e-9));  // frame 0 stays where it started
  const eval::AteResult ate = eval::absolute_trajectory_error(test::estimate_of(system), scene.trajectory());
  std::printf("synthetic tiny: ATE RMSE %.3f cm, tracking %.2f s, mapping %.2f s\n", ate.translation.rmse * 100,
              tracking, mapping);
  EXPECT_LT(ate.translation.rmse, 0.01);

  // The field holds a surface: marching cubes of its density gives a non-empty mesh near the walls.
  FieldQuery query(*system.map(), 1 << 14);
  const auto& box = system.map()->box();
  const eval::DensityGrid grid = eval::sample_density_grid(
      Eigen::AlignedBox3f(box.minimum.cast<float>(), box.maximum.cast<float>()), 0.1f,
      [&](const std::vector<Eigen::Vector3f>& points, std::vector<float>& values) { query.density(points, values); });
  EXPECT_FALSE(eval::marching_cubes(grid, query.surface_density()).empty());
}

TEST_F(GpuTest, AfterResetTheSystemStartsANewMapAsAFreshOneWould) {
  SlamOptions options = ci_options();
  // Three maps start here; what a reset must get right does not depend on how well they fit.
  options.mapping.first_frame_iterations = 10;
  const io::SyntheticSceneOptions scene_options = tiny_scene_options(4);
  const io::SyntheticScene scene(scene_options);
  System reused(ctx(), options);
  for (uint32_t i = 0; i < 2; ++i) reused.process(scene.render(i));
  reused.reset();
  EXPECT_EQ(reused.frames_processed(), 0u);
  EXPECT_EQ(reused.map(), nullptr);
  EXPECT_TRUE(reused.trajectory().empty());

  // The second half of the sequence, once after the reset and once on a system of its own.
  System fresh(ctx(), options);
  for (uint32_t i = 2; i < scene_options.frames; ++i) {
    const FrameResult after_reset = reused.process(scene.render(i));
    const FrameResult alone = fresh.process(scene.render(i));
    EXPECT_EQ(after_reset.index, alone.index);
    EXPECT_EQ(after_reset.keyframe, alone.keyframe);
  }
  ASSERT_NE(reused.map(), nullptr);
  EXPECT_TRUE(reused.map()->box().minimum.isApprox(fresh.map()->box().minimum));
  EXPECT_TRUE(reused.map()->box().maximum.isApprox(fresh.map()->box().maximum));
  EXPECT_EQ(reused.map()->keyframes().size(), fresh.map()->keyframes().size());
  const auto poses = reused.trajectory(), expected = fresh.trajectory();
  ASSERT_EQ(poses.size(), expected.size());
  EXPECT_TRUE(poses[0].pose.isApprox(scene.pose(2), 1e-9)) << "the new map's world is its first frame's";
  // Float atomics may add in another order from run to run: the two runs agree to a tenth of a millimetre.
  for (size_t i = 0; i < poses.size(); ++i)
    EXPECT_LT((poses[i].pose.translation() - expected[i].pose.translation()).norm(), 1e-4) << "frame " << i;
}

TEST_F(GpuTest, FirstThirtyTumFramesTrackWithinTheBound) {
  const std::filesystem::path folder = slaim::test::shared_dataset_or_skip("tum_fr1_xyz_150", "rgb.txt");
  if (folder.empty()) return;
  io::Config config = io::Config::load(test::configs_folder() / "ci_tum.yaml");
  config.set("dataset.path", "\"" + folder.string() + "\"", "test");
  io::DatasetOptions dataset_options;
  const SlamOptions options = test::read_options(config, &dataset_options);
  const auto dataset = io::open_dataset(dataset_options);
  ASSERT_EQ(dataset->size(), 30u);
  System system(ctx(), options);
  for (size_t i = 0; i < dataset->size(); ++i) system.process(dataset->frame(i));
  const eval::AteResult ate = eval::absolute_trajectory_error(test::estimate_of(system), *dataset->ground_truth());
  std::printf("TUM fr1/xyz, 30 frames: ATE RMSE %.3f cm\n", ate.translation.rmse * 100);
  EXPECT_LT(ate.translation.rmse, 0.02);
}

}  // namespace
}  // namespace slaim::slam
