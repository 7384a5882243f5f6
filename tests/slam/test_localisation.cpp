// Localisation against a saved map (System::load_map with io::load_checkpoint): a second pass
// over the tiny synthetic room tracked against the map of a first pass, the map left as it was,
// and settings that would render the map differently refused by name.
#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "slam_test_support.hpp"
#include "slaim/eval/ate.hpp"
#include "slaim/io/checkpoint.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/slam/system.hpp"
#include "support/gpu_test.hpp"

namespace slaim::slam {
namespace {

using slaim::test::GpuTest;

// The room at 80x60.
io::SyntheticSceneOptions scene_options(uint32_t frames) {
  io::SyntheticSceneOptions options;
  options.width = 80;
  options.height = 60;
  options.frames = frames;
  return options;
}

io::Config ci_config() { return io::Config::load(test::configs_folder() / "ci.yaml"); }

// A first pass over `frames` frames with configs/ci.yaml (and `config` changed as it says):
// its checkpoint folder.
std::filesystem::path first_pass_checkpoint(uint32_t frames, io::Config config = ci_config()) {
  const std::filesystem::path dir = slaim::test::scratch_directory("localisation") / "checkpoint";
  const io::SyntheticScene scene(scene_options(frames));
  System system(slaim::test::context(), test::read_options(config));
  for (uint32_t i = 0; i < frames; ++i) system.process(scene.render(i));
  io::save_checkpoint(dir, system, config);
  return dir;
}

std::string error_of(const std::function<void()>& call) {
  try {
    call();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST_F(GpuTest, ASecondPassIsTrackedAgainstTheFrozenMap) {
  const SlamOptions options = test::read_options(ci_config());
  const uint32_t frames = 6;
  io::LoadedCheckpoint loaded = io::load_checkpoint(ctx(), first_pass_checkpoint(frames), options);
  const Map& map = *loaded.map;
  const std::vector<float> grid_before = map.store().download(field::kHashGrid);
  const std::vector<uint32_t> occupancy_before = map.occupancy().host_bits();
  const size_t keyframes_before = map.keyframes().size();
  // The second pass: the same room and path, with depth noise and holes the first pass had not.
  io::SyntheticSceneOptions second = scene_options(frames);
  second.depth_noise = 0.002;
  second.hole_fraction = 0.05;
  const io::SyntheticScene scene(second);
  System system(ctx(), options);
  system.load_map(std::move(loaded.map));
  EXPECT_TRUE(system.localising());
  EXPECT_THROW(system.refine_map(), std::logic_error) << "a loaded map stays frozen";
  for (uint32_t i = 0; i < second.frames; ++i) {
    const FrameResult result = system.process(scene.render(i));
    EXPECT_FALSE(result.keyframe || result.mapped) << "frame " << i;
    // (A frame can still be lost when tracking from a prediction this close does not lower the loss.)
    EXPECT_NE(result.lost_reason, LostReason::too_little_depth) << "frame " << i;
    if (i > 0) {
      EXPECT_GT(result.tracking.iterations, 0u);
    }
  }
  const Map& frozen = *system.map();
  EXPECT_EQ(frozen.keyframes().size(), keyframes_before);
  EXPECT_EQ(frozen.store().download(field::kHashGrid), grid_before) << "localisation changed the field";
  EXPECT_EQ(frozen.occupancy().host_bits(), occupancy_before) << "localisation changed the occupancy grid";
  const auto poses = system.trajectory();
  ASSERT_EQ(poses.size(), second.frames);
  EXPECT_TRUE(poses[0].pose.isApprox(scene.pose(0), 1e-12)) << "the first frame is placed at its ground truth";
  for (const auto& p : poses) EXPECT_FALSE(p.keyframe);
  const eval::AteResult ate = eval::absolute_trajectory_error(test::estimate_of(system), scene.trajectory());
  std::printf("synthetic tiny, localisation on the first pass's map: ATE RMSE %.3f cm\n", ate.translation.rmse * 100);
  EXPECT_LT(ate.translation.rmse, 0.01);

  // A reset keeps the loaded map: the next frame starts a new localisation.
  system.reset();
  EXPECT_TRUE(system.localising());
  ASSERT_NE(system.map(), nullptr);
  EXPECT_TRUE(system.trajectory().empty());
  Frame without_truth = scene.render(3);
  without_truth.ground_truth.reset();
  EXPECT_TRUE(system.process(without_truth).pose.isApprox(Eigen::Isometry3d::Identity()))
      << "without ground truth the first frame is placed at the map's origin";
}

TEST_F(GpuTest, SettingsThatRenderTheMapDifferentlyAreRefusedByName) {
  // What is checked does not depend on how well the map fits: one frame, briefly mapped.
  io::Config quick = ci_config();
  quick.set("mapping.first_frame_iterations", "2", "test");
  const std::filesystem::path checkpoint = first_pass_checkpoint(1, quick);
  struct Case {
    const char* key;
    const char* value;
  };
  for (const Case& c : {Case{"render.grid_resolution", "32"}, Case{"field.log2_table_size", "13"},
                        Case{"scene.cell_size", "0.03"}, Case{"render.max_samples_per_ray", "64"},
                        Case{"scene.box_min", "[-2, -1.6, -0.1]"}}) {
    io::Config config = ci_config();
    config.set(c.key, c.value, "test");
    const SlamOptions options = test::read_options(config);
    const std::string message = error_of([&] { io::load_checkpoint(ctx(), checkpoint, options); });
    EXPECT_NE(message.find(c.key), std::string::npos) << c.key << ": " << message;
    EXPECT_NE(message.find(checkpoint.string()), std::string::npos) << message;
  }
  // Tracking and loss settings are the run's own.
  io::Config config = ci_config();
  config.set("tracking.iterations", "3", "test");
  config.set("loss.lambda_kl", "2", "test");
  const io::LoadedCheckpoint loaded = io::load_checkpoint(ctx(), checkpoint, test::read_options(config));
  EXPECT_EQ(loaded.map->options().tracking.iterations, 3u);
  EXPECT_EQ(loaded.map->options().loss.lambda_kl, 2.0f);

  // A map built for fewer rays than the system tracks with.
  SlamOptions wide = test::read_options(ci_config());
  wide.tracking.rays = 4096;
  System system(ctx(), wide);
  const std::string message =
      error_of([&] { system.load_map(io::load_checkpoint(ctx(), checkpoint).map); });
  EXPECT_NE(message.find("tracking.rays"), std::string::npos) << message;
  EXPECT_FALSE(system.localising());

  EXPECT_NE(error_of([&] { io::load_checkpoint(ctx(), checkpoint.parent_path() / "nothing", wide); })
                .find("nothing"),
            std::string::npos);
}

}  // namespace
}  // namespace slaim::slam
