// The whole system on small sequences: the synthetic room and the first frames of the shared
// TUM fr1/xyz subset, with bounds on the trajectory error (sized for lavapipe on two cores).
#include <gtest/gtest.h>

#include <cstdio>

#include "slam_test_support.hpp"
#include "slaim/eval/ate.hpp"
#include "slaim/eval/marching_cubes.hpp"
#include "slaim/eval/view_metrics.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/slam/field_query.hpp"
#include "slaim/slam/system.hpp"
#include "slaim/slam/view_renderer.hpp"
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

// Mapping from known poses: no frame is tracked, and neither BA nor the final steps move a pose
// away from the ground truth, while the map still trains.
TEST_F(GpuTest, GroundTruthPosesPlaceEveryFrameAndMappingKeepsThem) {
  SlamOptions options = ci_options();
  options.poses = PoseSource::ground_truth;
  options.mapping.first_frame_iterations = 20;
  const io::SyntheticSceneOptions scene_options = tiny_scene_options(6);
  const io::SyntheticScene scene(scene_options);
  System system(ctx(), options);
  uint32_t mapping_steps = 0;
  for (uint32_t i = 0; i < scene_options.frames; ++i) {
    const FrameResult result = system.process(scene.render(i));
    EXPECT_TRUE(result.pose.isApprox(scene.pose(i), 1e-12)) << "frame " << i;
    EXPECT_EQ(result.state, TrackingState::tracking) << "frame " << i;
    EXPECT_EQ(result.tracking.iterations, 0u) << "frame " << i << " was tracked";
    if (i > 0 && result.mapped) {
      ++mapping_steps;
      EXPECT_GT(result.local_ba.iterations + result.global_ba.iterations, 0u) << "frame " << i;
    }
  }
  EXPECT_GT(mapping_steps, 0u);
  auto expect_poses_unmoved = [&](const char* after) {
    const std::vector<TrajectoryPose> poses = system.trajectory();
    ASSERT_EQ(poses.size(), scene_options.frames);
    for (const TrajectoryPose& p : poses) EXPECT_TRUE(p.pose.isApprox(scene.pose(p.index), 1e-9)) << after << ", frame " << p.index;
    for (const Keyframe& k : system.map()->keyframes()) EXPECT_TRUE(k.pose.isApprox(scene.pose(k.frame_index), 1e-9)) << after;
  };
  expect_poses_unmoved("after the frames");
  // The map still trains (its loss falls too, but one step's first and last iterations draw
  // other rays, so their losses need not be in order).
  const std::vector<float> grid_before = system.map()->store().download(field::kHashGrid);
  const PhaseLosses refined = system.refine_map();
  EXPECT_GT(refined.iterations, 0u);
  EXPECT_NE(system.map()->store().download(field::kHashGrid), grid_before) << "the map did not train";
  expect_poses_unmoved("after a final global BA step");

  Frame unknown = scene.render(scene_options.frames - 1);
  unknown.ground_truth.reset();
  std::string message;
  try {
    system.process(unknown);
  } catch (const std::runtime_error& e) {
    message = e.what();
  }
  EXPECT_NE(message.find("no ground-truth pose"), std::string::npos) << message;
  EXPECT_NE(message.find("poses: ground_truth"), std::string::npos) << message;
  EXPECT_THROW(system.load_map(nullptr), std::invalid_argument) << "nothing to localise with the poses given";
}

TEST_F(GpuTest, FinalGlobalBaStepsFitEveryKeyframeCloserAndKeepTheFirstFixed) {
  const SlamOptions options = ci_options();
  const io::SyntheticSceneOptions scene_options = tiny_scene_options(6);
  const io::SyntheticScene scene(scene_options);
  System system(ctx(), options);
  EXPECT_THROW(system.refine_map(), std::logic_error) << "no map yet";
  for (uint32_t i = 0; i < scene_options.frames; ++i) system.process(scene.render(i));
  ASSERT_EQ(system.map()->keyframes().size(), 2u);
  // How well the map renders keyframe 1 (frame 4), at its pose as BA left it.
  auto keyframe_psnr = [&] {
    ViewRenderer renderer(*system.map());
    const Frame input = scene.render(4);
    const loss::ImageLevel view = renderer.render(system.map()->keyframes()[1].pose, input.intrinsics);
    return eval::view_errors(input.rgb, input.depth, view.rgb, view.depth).value().colour_psnr_db;
  };
  const double before = keyframe_psnr();
  const std::vector<TrajectoryPose> poses_before = system.trajectory();
  const uint32_t steps = 8;
  for (uint32_t k = 0; k < steps; ++k) {
    const PhaseLosses losses = system.refine_map();
    EXPECT_EQ(losses.iterations, options.mapping.global_iterations);
    EXPECT_TRUE(losses.parameters_finite);
  }
  const double after = keyframe_psnr();
  std::printf("keyframe 1 rendered: %.2f dB before %u final global BA steps, %.2f dB after\n", before, steps, after);
  EXPECT_GT(after, before + 1.0);
  const std::vector<TrajectoryPose> poses = system.trajectory();
  ASSERT_EQ(poses.size(), poses_before.size());
  EXPECT_TRUE(poses[0].pose.isApprox(poses_before[0].pose, 1e-12)) << "keyframe 0 anchors the world";
  EXPECT_FALSE(poses[4].pose.isApprox(poses_before[4].pose, 1e-12)) << "keyframe 1's pose was not refined";
  // Frame 5 follows its reference keyframe: its pose relative to frame 4 is kept.
  const Eigen::Isometry3d relative_before = poses_before[4].pose.inverse() * poses_before[5].pose;
  const Eigen::Isometry3d relative = poses[4].pose.inverse() * poses[5].pose;
  EXPECT_TRUE(relative.isApprox(relative_before, 1e-6));
  const eval::AteResult ate = eval::absolute_trajectory_error(test::estimate_of(system), scene.trajectory());
  EXPECT_LT(ate.translation.rmse, 0.01);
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
