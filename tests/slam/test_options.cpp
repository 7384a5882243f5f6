#include <gtest/gtest.h>

#include "slam_test_support.hpp"
#include "slaim/slam/map.hpp"
#include "slaim/slam/se3.hpp"

namespace slaim::slam {
namespace {

using test::configs_folder;
using test::read_options;

template <class F>
std::string error_of(F f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(SlamOptions, EveryShippedConfigReadsWithoutUnknownKeys) {
  size_t count = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(configs_folder())) {
    if (entry.path().extension() != ".yaml") continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_NO_THROW(read_options(io::Config::load(entry.path())));
    ++count;
  }
  EXPECT_GE(count, 30u);
}

TEST(SlamOptions, DatasetConfigsCarryThePapersSettings) {
  const SlamOptions tum = read_options(io::Config::load(configs_folder() / "tum" / "fr1_desk.yaml"));
  EXPECT_EQ(tum.tracking.iterations, 15u);
  EXPECT_EQ(tum.tracking.pyramid_level, 2u);
  EXPECT_EQ(tum.mapping.local_iterations, 15u);
  EXPECT_EQ(tum.mapping.global_iterations, 15u);
  EXPECT_EQ(tum.tracking.rays, 2048u);
  EXPECT_DOUBLE_EQ(tum.loss.sigma, 0.02);
  EXPECT_FLOAT_EQ(tum.loss.lambda_kl, 10.0f);
  EXPECT_EQ(tum.loss.depth_reduce, loss::DepthReduce::Median);  // the paper's median filter
  EXPECT_DOUBLE_EQ(tum.tracking.reach_margin, 3.0);  // not the paper's: raised rates for large motion
  // Local BA as the authors' code runs it: decoders fixed, the finest level only.
  EXPECT_TRUE(tum.mapping.local_freeze_decoders);
  EXPECT_EQ(tum.mapping.local_schedule.iterations, (std::vector<uint32_t>{0, 0, 15}));
  EXPECT_TRUE(tum.mapping.global_schedule.iterations.empty()) << "global BA keeps the even split over GPL 2";
  const SlamOptions authors = read_options(io::Config::load(configs_folder() / "tum" / "authors_code.yaml"));
  EXPECT_EQ(authors.loss.depth_reduce, loss::DepthReduce::Gaussian);
  EXPECT_DOUBLE_EQ(authors.tracking.reach_margin, 0.0);
  const SlamOptions large = read_options(io::Config::load(configs_folder() / "tum" / "large_motion.yaml"));
  EXPECT_DOUBLE_EQ(large.tracking.reach_margin, 0.0) << "its own rates reach far";
  EXPECT_FALSE(large.mapping.local_freeze_decoders) << "measured with the decoders trained in local BA";
  EXPECT_EQ(large.mapping.local_schedule.iterations, (std::vector<uint32_t>{5, 5, 5}));
  const SlamOptions replica = read_options(io::Config::load(configs_folder() / "replica" / "office3.yaml"));
  EXPECT_EQ(replica.mapping.local_iterations, 0u);
  EXPECT_EQ(replica.mapping.global_iterations, 20u);
  EXPECT_EQ(replica.tracking.rays, 4096u);
  EXPECT_DOUBLE_EQ(replica.scene.cell_size, 0.01);
  const SlamOptions scannet = read_options(io::Config::load(configs_folder() / "scannet" / "scene0000_00.yaml"));
  EXPECT_DOUBLE_EQ(scannet.loss.sharpness, 5000.0);
  EXPECT_EQ(scannet.mapping.rays, 4096u);
  const SlamOptions paper = read_options(io::Config::load(configs_folder() / "paper_default.yaml"));
  EXPECT_EQ(paper.tracking.rays, paper_default_options().tracking.rays);
  EXPECT_EQ(paper.tracking.iterations, 12u);
  EXPECT_EQ(paper.mapping.local_iterations + paper.mapping.global_iterations, 30u);
}

TEST(SlamOptions, AblationsAreSelectedByKeys) {
  const auto ablation = [](const char* name) {
    return read_options(io::Config::load(configs_folder() / "ablation" / (std::string(name) + ".yaml")));
  };
  EXPECT_EQ(ablation("no_kl").loss.target, loss::TerminationTarget::None);
  EXPECT_EQ(ablation("gaussian_kl").loss.target, loss::TerminationTarget::Gaussian);
  EXPECT_EQ(ablation("max_grid").coarse_to_fine, CoarseToFine::max_grid);
  EXPECT_EQ(ablation("no_coarse_to_fine").coarse_to_fine, CoarseToFine::none);
  EXPECT_EQ(ablation("c2f_tracking_only").mapping.pyramid_level, 0u);
  EXPECT_GT(ablation("c2f_tracking_only").tracking.pyramid_level, 0u);
  EXPECT_EQ(ablation("c2f_mapping_only").tracking.pyramid_level, 0u);
  EXPECT_EQ(ablation("local_ba_only").mapping.global_iterations, 0u);
  EXPECT_EQ(ablation("global_ba_only").mapping.local_iterations, 0u);
}

TEST(SlamOptions, PosesAreTrackedUnlessTheGroundTruthIsAskedFor) {
  const auto parse = [](const char* yaml) {
    return read_options(io::Config::parse(std::string("dataset: {type: tum, path: .}\n") + yaml, "test.yaml"));
  };
  EXPECT_EQ(parse("").poses, PoseSource::tracked);
  EXPECT_EQ(parse("poses: ground_truth").poses, PoseSource::ground_truth);
  EXPECT_EQ(read_options(io::Config::load(configs_folder() / "base.yaml")).poses, PoseSource::tracked);
}

TEST(SlamOptions, DepthIsMovedToTheColourTimeOnlyWhenAskedFor) {
  const auto parse = [](const char* yaml) {
    return read_options(io::Config::parse(std::string("dataset: {type: tum, path: .}\n") + yaml, "test.yaml"));
  };
  EXPECT_FALSE(parse("").align_depth_to_colour_time);
  EXPECT_TRUE(parse("align_depth_to_colour_time: true").align_depth_to_colour_time);
  EXPECT_NE(error_of([&] { parse("align_depth_to_colour_time: 3"); }).find("align_depth_to_colour_time"),
            std::string::npos);
}

TEST(SlamOptions, BadValuesNameTheKey) {
  const auto parse = [](const char* yaml) {
    return read_options(io::Config::parse(std::string("dataset: {type: tum, path: .}\n") + yaml, "test.yaml"));
  };
  EXPECT_NE(error_of([&] { parse("tracking: {iters: 3}"); }).find("tracking.iters"), std::string::npos);
  EXPECT_NE(error_of([&] { parse("loss: {target: laplace}"); }).find("loss.target"), std::string::npos);
  EXPECT_NE(error_of([&] { parse("loss: {depth_reduce: mean}"); }).find("loss.depth_reduce"), std::string::npos);
  EXPECT_NE(error_of([&] { parse("poses: known"); }).find("poses"), std::string::npos);
  EXPECT_NE(error_of([&] { parse("mapping: {rays: 0}"); }).find("mapping.rays"), std::string::npos);
  EXPECT_NE(error_of([&] { parse("tracking: {reach_margin: -1}"); }).find("tracking.reach_margin"), std::string::npos);
  EXPECT_NE(error_of([&] { parse("tracking: {max_reach_boost: 0.5}"); }).find("tracking.max_reach_boost"),
            std::string::npos);
  EXPECT_NE(error_of([&] { parse("scene: {box_min: [0, 0, 0]}"); }).find("box_max"), std::string::npos);
  EXPECT_NE(error_of([&] { parse("tracking: {rays: 100, pyramid_level: 2}"); }).find("tracking.rays"),
            std::string::npos);
  EXPECT_NE(error_of([&] { parse("render: {depth_band: -0.1}"); }).find("render.depth_band"), std::string::npos);
  EXPECT_NE(error_of([&] { parse("render: {cone_angle: 2}"); }).find("render.cone_angle"), std::string::npos);
  EXPECT_NE(error_of([&] { parse("render: {guided_samples: 64, max_samples_per_ray: 48}"); }).find("render.guided_samples"),
            std::string::npos);
  EXPECT_NE(error_of([&] { parse("mapping: {max_unmapped_translation: -0.01}"); }).find("mapping.max_unmapped_translation"),
            std::string::npos);
  EXPECT_NE(error_of([&] { parse("mapping: {max_unmapped_rotation_degrees: 200}"); })
                .find("mapping.max_unmapped_rotation_degrees"),
            std::string::npos);
}

TEST(SlamOptions, MotionLimitsReachTheMappingOptions) {
  const SlamOptions o = read_options(io::Config::parse(
      "dataset: {type: tum, path: .}\nmapping: {max_unmapped_translation: 0.04, max_unmapped_rotation_degrees: 2}\n",
      "test.yaml"));
  EXPECT_DOUBLE_EQ(o.mapping.max_unmapped_translation, 0.04);
  EXPECT_DOUBLE_EQ(o.mapping.max_unmapped_rotation_degrees, 2.0);
}

TEST(SlamOptions, MarchingKeysReachTheRenderOptions) {
  const SlamOptions o = read_options(io::Config::parse(
      "dataset: {type: tum, path: .}\nrender: {depth_band: 0, cone_angle: 0.004, guided_samples: 32, fine_band: 0.05}\n",
      "test.yaml"));
  EXPECT_EQ(o.render.depth_band, 0.0f);
  EXPECT_FLOAT_EQ(o.render.cone_angle, 0.004f);
  EXPECT_EQ(o.render.guided_samples, 32u);
  EXPECT_FLOAT_EQ(o.render.fine_band, 0.05f);
}

TEST(Se3, ConstantVelocityRepeatsTheLastMotion) {
  Eigen::Isometry3d a = Eigen::Isometry3d::Identity(), b = Eigen::Isometry3d::Identity();
  b.linear() = exp_so3({0.0, 0.1, 0.0});
  b.translation() = Eigen::Vector3d(0.1, 0.0, 0.0);
  const Eigen::Isometry3d c = constant_velocity(b, a);
  EXPECT_TRUE((c.matrix() - (b * b).matrix()).norm() < 1e-12);
  const Eigen::Isometry3d moved = apply_offset(b, {0.0, 0.0, 0.2, 0.0, 0.5, 0.0});
  EXPECT_TRUE((moved.linear() - exp_so3({0, 0, 0.2}) * b.linear()).norm() < 1e-12);
  EXPECT_TRUE((moved.translation() - Eigen::Vector3d(0.1, 0.5, 0.0)).norm() < 1e-12);
}

TEST(Schedule, IterationsSplitEvenlyFromTheTopLevelDown) {
  std::vector<uint32_t> levels;
  for (uint32_t i = 0; i < 15; ++i) levels.push_back(Map::schedule_level(i, 15, 2));
  EXPECT_EQ(std::count(levels.begin(), levels.end(), 2u), 5);
  EXPECT_EQ(std::count(levels.begin(), levels.end(), 1u), 5);
  EXPECT_EQ(std::count(levels.begin(), levels.end(), 0u), 5);
  EXPECT_TRUE(std::is_sorted(levels.rbegin(), levels.rend()));
  EXPECT_EQ(Map::schedule_level(3, 4, 0), 0u);
}

TEST(SceneBox, FirstFrameDepthPlusMargin) {
  Frame frame;
  frame.intrinsics = {4, 2, 2.0, 2.0, 1.5, 0.5};
  frame.depth = {1, 1, 1, 1, 2, 2, 2, 2};
  frame.rgb.assign(24, 0);
  const render::SceneBox box = scene_box_from_depth(frame, Eigen::Isometry3d::Identity(), 0.5);
  EXPECT_NEAR(box.minimum.z(), -0.5, 1e-12);  // the camera centre is inside
  EXPECT_NEAR(box.maximum.z(), 1.5, 1e-12);   // rows 0 only (every second pixel): depth 1
  EXPECT_NEAR(box.minimum.x(), (0 - 1.5) / 2.0 - 0.5, 1e-12);
  const field::FieldConfig config = field_config_for_box({}, box, 0.02);
  EXPECT_EQ(config.grid.finest_resolution, static_cast<uint32_t>(std::ceil(box.side() / 0.02)));
}

TEST(SlamOptions, LocalisationTakesTheRunsTrackingAndRefusesWhatRendersDifferently) {
  const SlamOptions map = read_options(io::Config::load(configs_folder() / "ci.yaml"));
  SlamOptions run = map;
  run.tracking.iterations = 3;
  run.loss.lambda_kl = 4.0f;
  run.mapping.local_iterations = 1;
  const SlamOptions merged = localisation_options(map, run);
  EXPECT_EQ(merged.tracking.iterations, 3u);
  EXPECT_EQ(merged.loss.lambda_kl, 4.0f);
  EXPECT_EQ(merged.mapping.local_iterations, map.mapping.local_iterations) << "the map's own settings stay";

  auto refused = [&](const std::string& key, auto change) {
    SlamOptions other = map;
    change(other);
    const std::string message = error_of([&] { localisation_options(map, other); });
    EXPECT_NE(message.find(key + " is "), std::string::npos) << key << ": " << message;
  };
  refused("render.step", [](SlamOptions& o) { o.render.step *= 2; });
  refused("render.coarse_skip", [](SlamOptions& o) { o.render.coarse_skip = !o.render.coarse_skip; });
  refused("render.occupancy_threshold", [](SlamOptions& o) { o.render.occupancy.threshold_cap = 0.5f; });
  refused("field.color_hidden", [](SlamOptions& o) { o.field.colour_hidden = 16; });
  refused("coarse_to_fine", [](SlamOptions& o) { o.coarse_to_fine = CoarseToFine::none; });
  refused("scene.box_max", [](SlamOptions& o) { o.scene.box_max = Eigen::Vector3d(3, 3, 3); });
  // A run without a box tracks in the map's.
  SlamOptions no_box = map;
  no_box.scene.box_min.reset();
  no_box.scene.box_max.reset();
  EXPECT_NO_THROW(localisation_options(map, no_box));
}

}  // namespace
}  // namespace slaim::slam
