#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <tuple>

#include "slam_test_support.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/slam/map.hpp"
#include "slaim/slam/schedule.hpp"
#include "slaim/slam/system.hpp"
#include "support/gpu_test.hpp"

namespace slaim::slam {
namespace {

using test::configs_folder;
using ::slaim::test::GpuTest;
using test::read_options;

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

// A camera `metres` along x and `degrees` about y from the origin.
Eigen::Isometry3d moved(double metres, double degrees) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translate(Eigen::Vector3d(metres, 0, 0));
  pose.rotate(Eigen::AngleAxisd(degrees * M_PI / 180.0, Eigen::Vector3d::UnitY()));
  return pose;
}

TEST(MappingDecision, KeyframesAndTheIntervalMapAFrameAndSoDoesMotionBeyondEitherLimit) {
  MappingOptions mapping;
  mapping.keyframe_interval = 5;
  mapping.interval = 2;
  const Eigen::Isometry3d here = moved(0, 0);
  // Without limits the interval alone decides, as before the limits existed.
  for (uint32_t i = 1; i < 12; ++i) {
    const MappingDecision d = decide_mapping(mapping, i, true, moved(1.0, 90.0), here);
    EXPECT_EQ(d.keyframe, i % 5 == 0) << i;
    EXPECT_EQ(d.mapped, i % 5 == 0 || i % 2 == 0) << i;
  }
  mapping.max_unmapped_translation = 0.04;
  mapping.max_unmapped_rotation_degrees = 2.0;
  // Frame 3 is on neither interval: only its motion from the last mapped frame maps it.
  EXPECT_FALSE(decide_mapping(mapping, 3, true, moved(0.039, 1.9), here).mapped);
  EXPECT_TRUE(decide_mapping(mapping, 3, true, moved(0.041, 0.0), here).mapped);
  EXPECT_TRUE(decide_mapping(mapping, 3, true, moved(0.0, 2.1), here).mapped);
  EXPECT_FALSE(decide_mapping(mapping, 3, true, moved(0.041, 0.0), here).keyframe) << "motion maps, it makes no keyframe";
  // Measured from the last mapped frame's pose, wherever that is; in the camera's own frame as
  // much as in the world's.
  const Eigen::Isometry3d there = moved(0.5, 30.0);
  EXPECT_FALSE(decide_mapping(mapping, 3, true, there * moved(0.03, 1.0), there).mapped);
  EXPECT_TRUE(decide_mapping(mapping, 3, true, there * moved(0.0, 2.5), there).mapped);
  // One limit alone.
  mapping.max_unmapped_rotation_degrees = 0;
  EXPECT_FALSE(decide_mapping(mapping, 3, true, moved(0.0, 45.0), here).mapped);
  EXPECT_TRUE(decide_mapping(mapping, 3, true, moved(0.05, 0.0), here).mapped);
  // A frame without depth enough is neither mapped nor a keyframe, whatever moved.
  const MappingDecision unusable = decide_mapping(mapping, 5, false, moved(1.0, 0.0), here);
  EXPECT_FALSE(unusable.mapped || unusable.keyframe);
}

TEST(LargeCorrection, AFrameAfterACorrectionBeyondEitherLimitOrTheFirstTrackedTakesTheLongerSchedule) {
  TrackingOptions tracking;
  EXPECT_FALSE(tracking.large_correction_on());
  EXPECT_FALSE(tracks_with_large_correction_schedule(tracking, std::nullopt)) << "off: never, not even the first frame";
  EXPECT_FALSE(tracks_with_large_correction_schedule(tracking, PoseCorrection{1.0, 1.0}));
  tracking.large_correction_translation = 0.015;
  tracking.large_correction_rotation_degrees = 1.0;
  const double degree = M_PI / 180.0;
  EXPECT_TRUE(tracks_with_large_correction_schedule(tracking, std::nullopt)) << "no velocity yet";
  EXPECT_FALSE(tracks_with_large_correction_schedule(tracking, PoseCorrection{0.9 * degree, 0.014}));
  EXPECT_TRUE(tracks_with_large_correction_schedule(tracking, PoseCorrection{0.0, 0.016}));
  EXPECT_TRUE(tracks_with_large_correction_schedule(tracking, PoseCorrection{1.1 * degree, 0.0}))
      << "the rotation is compared in degrees";
  // One limit alone: the other never triggers.
  tracking.large_correction_rotation_degrees = 0;
  EXPECT_TRUE(tracking.large_correction_on());
  EXPECT_FALSE(tracks_with_large_correction_schedule(tracking, PoseCorrection{90 * degree, 0.0}));
  EXPECT_TRUE(tracks_with_large_correction_schedule(tracking, PoseCorrection{0.0, 0.02}));
}

TEST(LargeCorrection, AFrameWhosePredictedMotionPassesEitherLimitTakesTheLongerScheduleToo) {
  const double degree = M_PI / 180.0;
  Eigen::Isometry3d from = Eigen::Isometry3d::Identity();
  from.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  from.translation() = Eigen::Vector3d(0.5, -1.0, 2.0);
  Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
  step.linear() = Eigen::AngleAxisd(2.0 * degree, Eigen::Vector3d(0, 1, 1).normalized()).toRotationMatrix();
  step.translation() = Eigen::Vector3d(0.03, 0.0, 0.04);
  const PoseCorrection motion = motion_between(from, from * step);
  EXPECT_NEAR(motion.translation, 0.05, 1e-12) << "the distance between the two camera centres";
  EXPECT_NEAR(motion.rotation, 2.0 * degree, 1e-12) << "the angle between the two orientations";

  TrackingOptions tracking;
  tracking.large_motion_translation = 0.03;
  tracking.large_motion_rotation_degrees = 3.0;
  EXPECT_TRUE(tracking.large_correction_on()) << "the motion limits alone turn the schedule on";
  const PoseCorrection small_correction{0.1 * degree, 0.001};
  EXPECT_TRUE(tracks_with_large_correction_schedule(tracking, std::nullopt)) << "the first frame tracked";
  EXPECT_FALSE(tracks_with_large_correction_schedule(tracking, small_correction)) << "no motion predicted yet";
  EXPECT_FALSE(tracks_with_large_correction_schedule(tracking, small_correction, PoseCorrection{2.9 * degree, 0.029}));
  EXPECT_TRUE(tracks_with_large_correction_schedule(tracking, small_correction, PoseCorrection{0.0, 0.031}));
  EXPECT_TRUE(tracks_with_large_correction_schedule(tracking, small_correction, PoseCorrection{3.1 * degree, 0.0}));
  EXPECT_FALSE(tracks_with_large_correction_schedule(tracking, PoseCorrection{90 * degree, 1.0}, std::nullopt))
      << "without correction limits a correction never triggers it";
  tracking.large_correction_translation = 0.03;
  EXPECT_TRUE(tracks_with_large_correction_schedule(tracking, PoseCorrection{0.0, 0.04}, PoseCorrection{0.0, 0.0}));
}

TEST(LargeCorrection, ItsScheduleReplacesTrackingsOnlyWhenOnAndIsCheckedAndSizedThen) {
  SlamOptions options;
  options.tracking.iterations = 15;
  options.tracking.pyramid_level = 2;
  options.tracking.rays = 2048;
  options.mapping.rays = 2048;
  options.mapping.first_frame_iterations = 10;
  LevelSchedule& large = options.tracking.large_correction_schedule;
  large.iterations = {20, 20, 10};
  large.pose_update_interval = {5, 5, 1};
  large.rays = {4096, 2048, 2048};
  // Off, the schedule is neither run nor checked nor sized for.
  EXPECT_EQ(plan_tracking(options.tracking, options, true).size(), 15u);
  large.iterations = {1, 1, 1, 1};
  options.validate();
  EXPECT_EQ(options.max_rays(), 2048u);
  EXPECT_EQ(max_phase_iterations(options), 15u);
  large.iterations = {20, 20, 10};
  options.tracking.large_correction_translation = 0.015;
  options.validate();
  EXPECT_EQ(plan_tracking(options.tracking, options, false).size(), 15u);
  const std::vector<IterationPlan> plan = plan_tracking(options.tracking, options, true);
  ASSERT_EQ(plan.size(), 50u);
  std::vector<uint32_t> steps(3, 0);
  for (const IterationPlan& p : plan) steps[p.stage] += p.step_pose ? 1 : 0;
  EXPECT_EQ(steps, (std::vector<uint32_t>{10, 4, 4})) << "stages 0, 1, 2: every 1, 5 and 5 iterations";
  EXPECT_EQ(plan.front().rays, 4096u);
  EXPECT_EQ(options.max_rays(), 4096u);
  EXPECT_EQ(most_tracking_rays(options.tracking), 4096u);
  EXPECT_EQ(max_phase_iterations(options), 50u) << "the loss slots of the longer phase";
  large = {};
  large.iterations = {1, 1, 1, 1};
  EXPECT_NE(error_of([&] { options.validate(); })
                .find("tracking.large_correction_schedule lists 4 levels, more than tracking.pyramid_level"),
            std::string::npos);
}

TEST(PhasePlan, WithoutAScheduleIterationsSplitEvenlyAndPosesStepEveryKOverThePhase) {
  const std::vector<IterationPlan> plan = plan_phase({15, 2, 5}, {}, CoarseToFine::pyramid, 16, 4, "mapping");
  ASSERT_EQ(plan.size(), 15u);
  for (uint32_t i = 0; i < 15; ++i) {
    EXPECT_EQ(plan[i].stage, Map::schedule_level(i, 15, 2)) << i;
    EXPECT_EQ(plan[i].loss_level, plan[i].stage);
    EXPECT_EQ(plan[i].active_grid_levels, 16u);
    EXPECT_EQ(plan[i].step_pose, (i + 1) % 5 == 0) << i;
    EXPECT_EQ(plan[i].colour_weight, 1.0);
  }
  // The last iteration always steps, so a phase never ends with unapplied gradients.
  const std::vector<IterationPlan> odd = plan_phase({7, 1, 5}, {}, CoarseToFine::pyramid, 16, 4, "mapping");
  EXPECT_TRUE(odd[4].step_pose);
  EXPECT_FALSE(odd[5].step_pose);
  EXPECT_TRUE(odd[6].step_pose);
}

TEST(PhasePlan, MaxGridDropsLevelsPerStageAndNoneStaysAtTheFinest) {
  const std::vector<IterationPlan> mg = plan_phase({6, 2, 1}, {}, CoarseToFine::max_grid, 16, 4, "tracking");
  EXPECT_EQ(mg.front().loss_level, 0u);
  EXPECT_EQ(mg.front().active_grid_levels, 8u);
  EXPECT_EQ(mg[2].active_grid_levels, 12u);
  EXPECT_EQ(mg.back().active_grid_levels, 16u);
  LevelSchedule schedule;
  schedule.max_grid_fraction = {0.3, 1.0};
  schedule.colour_weight = {0.5, 1.0};
  for (const IterationPlan& p : plan_phase({4, 1, 1}, schedule, CoarseToFine::none, 16, 4, "tracking")) {
    EXPECT_EQ(p.loss_level, 0u);
    EXPECT_EQ(p.active_grid_levels, 16u) << "no coarse-to-fine: every grid level";
  }
}

TEST(PhasePlan, AKlWeightPerLevelScalesTheKlTermOfItsIterationsOnly) {
  LevelSchedule schedule;
  schedule.kl_weight = {0.0, 0.25, 1.0};
  const std::vector<IterationPlan> plan = plan_phase({6, 2, 1}, schedule, CoarseToFine::pyramid, 16, 4, "tracking.schedule");
  ASSERT_EQ(plan.size(), 6u);
  for (const IterationPlan& p : plan) {
    EXPECT_DOUBLE_EQ(p.kl_weight, p.stage == 2 ? 0.0 : p.stage == 1 ? 0.25 : 1.0) << p.stage;
    EXPECT_DOUBLE_EQ(p.colour_weight, 1.0);
    EXPECT_DOUBLE_EQ(p.depth_weight, 1.0);
  }
  for (const IterationPlan& p : plan_phase({6, 2, 1}, {}, CoarseToFine::pyramid, 16, 4, "tracking.schedule"))
    EXPECT_DOUBLE_EQ(p.kl_weight, 1.0) << "without a schedule the KL weight is the phase's";
  schedule.kl_weight = {0.0, 1.0};
  schedule.iterations = {1, 2, 3};
  EXPECT_NE(error_of([&] { plan_phase({6, 2, 1}, schedule, CoarseToFine::pyramid, 16, 4, "tracking.schedule"); })
                .find("tracking.schedule.kl_weight lists 2 levels"),
            std::string::npos);
}

TEST(PhasePlan, RaysPerLevelReplaceThePhasesAndSizeTheRenderer) {
  LevelSchedule schedule;
  schedule.rays = {8192, 4096, 2048};
  for (const IterationPlan& p : plan_phase({6, 2, 1}, schedule, CoarseToFine::pyramid, 16, 4, "tracking.schedule"))
    EXPECT_EQ(p.rays, p.stage == 2 ? 8192u : p.stage == 1 ? 4096u : 2048u) << p.stage;
  for (const IterationPlan& p : plan_phase({6, 2, 1, 1024}, {}, CoarseToFine::pyramid, 16, 4, "tracking.schedule"))
    EXPECT_EQ(p.rays, 1024u) << "without a schedule the phase's rays";
  SlamOptions options;
  options.tracking.pyramid_level = 2;
  options.tracking.rays = 2048;
  options.mapping.rays = 4096;
  EXPECT_EQ(options.max_rays(), 4096u);
  options.tracking.schedule = schedule;
  options.validate();
  EXPECT_EQ(options.max_rays(), 8192u);
  options.mapping.global_schedule.rays = {16384};
  EXPECT_EQ(options.max_rays(), 16384u);
  options.tracking.schedule.rays = {100, 4096, 2048};
  EXPECT_NE(error_of([&] { options.validate(); }).find("tracking.schedule.rays: 100 rays at level 2 are fewer than one patch there (169)"),
            std::string::npos);
}

TEST(PhasePlan, TheLargeMotionConfigKeepsTheKlTermAtTheFinestStageOnly) {
  const SlamOptions options = read_options(io::Config::load(configs_folder() / "tum" / "large_motion.yaml"));
  options.validate();
  EXPECT_EQ(options.coarse_to_fine, CoarseToFine::none);
  EXPECT_EQ(options.max_rays(), 8192u);
  const TrackingOptions& t = options.tracking;
  EXPECT_TRUE(t.keep_best_pose);
  EXPECT_EQ(options.render.depth_band, 0.0f) << "the TUM settings' whole-ray march";
  const std::vector<IterationPlan> plan = plan_phase({t.iterations, t.pyramid_level, 1, t.rays}, t.schedule,
                                                     options.coarse_to_fine, 16, 4, "tracking.schedule");
  ASSERT_EQ(plan.size(), 15u);
  for (const IterationPlan& p : plan) {
    EXPECT_EQ(p.loss_level, 0u);
    EXPECT_DOUBLE_EQ(p.kl_weight, p.stage == 0 ? 1.0 : 0.0) << p.stage;
    EXPECT_EQ(p.rays, p.stage == 2 ? 8192u : 2048u) << p.stage;
    EXPECT_DOUBLE_EQ(p.translation_learning_rate_scale, p.stage == 2 ? 1.0 : p.stage == 1 ? 0.3 : 0.1) << p.stage;
  }
}

TEST(PhasePlan, TheAuthorsTrackingScheduleGivesEveryLevelItsIterationsAndFactors) {
  const SlamOptions options = read_options(io::Config::load(configs_folder() / "tum" / "authors_code.yaml"));
  const TrackingOptions& t = options.tracking;
  const std::vector<IterationPlan> plan = plan_phase({t.iterations, t.pyramid_level, 1}, t.schedule,
                                                     CoarseToFine::pyramid, 16, 4, "tracking.schedule");
  ASSERT_EQ(plan.size(), 50u);
  EXPECT_EQ(scheduled_iterations(t.iterations, t.schedule), 50u);
  for (uint32_t i = 0; i < 50; ++i) {
    const uint32_t stage = i < 20 ? 2 : i < 40 ? 1 : 0;
    const uint32_t j = i < 20 ? i : i < 40 ? i - 20 : i - 40;
    EXPECT_EQ(plan[i].stage, stage) << i;
    EXPECT_EQ(plan[i].loss_level, stage);
    EXPECT_EQ(plan[i].active_grid_levels, stage == 2 ? 5u : stage == 1 ? 8u : 16u) << i;
    EXPECT_DOUBLE_EQ(plan[i].translation_learning_rate_scale, stage == 2 ? 0.2 : stage == 1 ? 0.4 : 1.0);
    EXPECT_DOUBLE_EQ(plan[i].rotation_learning_rate_scale, 1.0);
    EXPECT_EQ(plan[i].step_pose, stage == 0 || (j + 1) % 5 == 0) << i;
  }
  EXPECT_EQ(t.border_margin, 40u);
  EXPECT_TRUE(t.keep_best_pose) << "their tracker returns the lowest-loss pose of the finest level";
  EXPECT_DOUBLE_EQ(*t.lambda_kl, 0.001);
  const MappingOptions& m = options.mapping;
  EXPECT_TRUE(m.local_freeze_decoders);
  EXPECT_DOUBLE_EQ(*m.lambda_kl, 0.5);
  EXPECT_EQ(scheduled_iterations(m.local_iterations, m.local_schedule), 16u);
  const std::vector<IterationPlan> local = plan_phase({m.local_iterations, m.pyramid_level, m.pose_update_interval},
                                                      m.local_schedule, CoarseToFine::pyramid, 16, 4, "local");
  ASSERT_EQ(local.size(), 16u);
  EXPECT_TRUE(std::all_of(local.begin(), local.end(), [](const IterationPlan& p) { return p.loss_level == 0; }));
  const std::vector<IterationPlan> global = plan_phase({m.global_iterations, m.pyramid_level, m.pose_update_interval},
                                                       m.global_schedule, CoarseToFine::pyramid, 16, 4, "global");
  ASSERT_EQ(global.size(), 100u);
  EXPECT_EQ(global[0].active_grid_levels, 2u);
  EXPECT_DOUBLE_EQ(global[0].colour_weight, 0.01);
  EXPECT_DOUBLE_EQ(global[0].depth_weight, 0.5);
  EXPECT_DOUBLE_EQ(global[0].rotation_learning_rate_scale, 0.02);
  EXPECT_DOUBLE_EQ(global[0].translation_learning_rate_scale, 0.01);
  EXPECT_DOUBLE_EQ(global[99].rotation_learning_rate_scale, 0.5);
  EXPECT_EQ(std::count_if(global.begin(), global.begin() + 40, [](const IterationPlan& p) { return p.step_pose; }), 2);
  EXPECT_EQ(std::count_if(global.begin() + 70, global.end(), [](const IterationPlan& p) { return p.step_pose; }), 6);
  EXPECT_DOUBLE_EQ(t.translation_learning_rate, 5e-4);
  EXPECT_DOUBLE_EQ(t.rotation_learning_rate, 2e-3);
  EXPECT_EQ(m.rays, 4096u);
  EXPECT_EQ(options.render.depth_band, 0.0f) << "the authors' code marches the whole ray";
  EXPECT_EQ(options.render.guided_samples, 32u);
  EXPECT_GT(options.render.occupancy_update_interval, 0u);
  EXPECT_EQ(max_phase_iterations(options), 300u) << "the first frame's 300 iterations are the longest phase";
}

// The reach of a phase, each learning rate times its factor summed over the pose steps.
double reach_of(const std::vector<IterationPlan>& plan, double learning_rate, double IterationPlan::*scale) {
  double reach = 0;
  for (const IterationPlan& p : plan)
    if (p.step_pose) reach += learning_rate * (p.*scale);
  return reach;
}

TEST(PhasePlan, AWidenedReachIsTheMarginTimesTheExpectedCorrectionAndEndsAtTheConfiguredRates) {
  TrackingOptions t;
  t.rotation_learning_rate = t.translation_learning_rate = 1e-3;
  t.reach_margin = 2;
  const std::vector<IterationPlan> plain = plan_phase({15, 2, 1}, {}, CoarseToFine::pyramid, 16, 4, "tracking");
  ASSERT_NEAR(reach_of(plain, 1e-3, &IterationPlan::rotation_learning_rate_scale), 0.015, 1e-12);

  // Rotation needs 2 x 0.03 rad, four times the 0.015 the rates reach; translation's 2 x 5 mm is
  // within the 15 mm they reach and stays as configured.
  std::vector<IterationPlan> plan = plain;
  const ReachBoost boost = widen_reach(plan, t, {0.03, 0.005});
  EXPECT_NEAR(reach_of(plan, 1e-3, &IterationPlan::rotation_learning_rate_scale), 0.06, 1e-12);
  EXPECT_NEAR(boost.rotation, 1.0 + 0.045 / 0.0075, 1e-9) << "the boostable reach: 1e-3 x 15 / 2";
  EXPECT_DOUBLE_EQ(boost.translation, 1.0);
  EXPECT_NEAR(plan.front().rotation_learning_rate_scale, boost.rotation, 1e-12);
  EXPECT_NEAR(plan.back().rotation_learning_rate_scale, 1.0, 1e-12) << "the last step keeps the configured rate";
  for (size_t i = 0; i < plan.size(); ++i) {
    EXPECT_DOUBLE_EQ(plan[i].translation_learning_rate_scale, 1.0) << i;
    if (i > 0) {
      EXPECT_NEAR(plan[i - 1].rotation_learning_rate_scale - plan[i].rotation_learning_rate_scale,
                  (boost.rotation - 1.0) / 14, 1e-12)
          << "falls linearly, " << i;
    }
  }

  // Far beyond the cap: max_reach_boost times the rates at the first step.
  plan = plain;
  t.max_reach_boost = 3;
  EXPECT_DOUBLE_EQ(widen_reach(plan, t, {1.0, 1.0}).translation, 3.0);
  EXPECT_DOUBLE_EQ(plan.front().translation_learning_rate_scale, 3.0);
  t.max_reach_boost = 10;

  // A schedule's own factors stay in the product, and an iteration that only accumulates
  // gradients takes the factor of the step it feeds.
  LevelSchedule schedule;
  schedule.iterations = {4, 4};
  schedule.translation_learning_rate_scale = {0.5, 1.0};
  schedule.pose_update_interval = {2, 1};
  const std::vector<IterationPlan> scheduled = plan_phase({0, 1, 1}, schedule, CoarseToFine::pyramid, 16, 4, "tracking");
  plan = scheduled;
  const ReachBoost scheduled_boost = widen_reach(plan, t, {0.0, 0.01});
  EXPECT_DOUBLE_EQ(scheduled_boost.rotation, 1.0) << "no rotation correction expected";
  EXPECT_NEAR(reach_of(plan, 1e-3, &IterationPlan::translation_learning_rate_scale), 0.02, 1e-12);
  EXPECT_NEAR(plan[0].translation_learning_rate_scale, plan[1].translation_learning_rate_scale, 1e-12);
  EXPECT_NEAR(plan[0].translation_learning_rate_scale, 0.5 * scheduled_boost.translation, 1e-12);
  EXPECT_NEAR(plan.back().translation_learning_rate_scale, 1.0, 1e-12);

  // Off (margin 0), or nothing to reach: the plan as it was.
  for (const auto& [margin, expected] : {std::pair{0.0, PoseCorrection{1.0, 1.0}}, std::pair{2.0, PoseCorrection{}}}) {
    t.reach_margin = margin;
    plan = plain;
    const ReachBoost none = widen_reach(plan, t, expected);
    EXPECT_DOUBLE_EQ(none.rotation, 1.0);
    EXPECT_DOUBLE_EQ(none.translation, 1.0);
    for (size_t i = 0; i < plan.size(); ++i)
      EXPECT_DOUBLE_EQ(plan[i].rotation_learning_rate_scale, plain[i].rotation_learning_rate_scale) << i;
  }
}

// keep_best_pose: the last iteration only evaluates the pose kept, so it is no pose step, and a
// widened reach is spread over the steps that are taken.
TEST(PhasePlan, KeepingTheBestPoseTakesNoStepAtTheLastIterationAndTheReachCountsOnlyTheSteps) {
  SlamOptions options;
  options.coarse_to_fine = CoarseToFine::none;
  options.tracking.iterations = 10;
  options.tracking.rotation_learning_rate = options.tracking.translation_learning_rate = 1e-3;
  EXPECT_TRUE(plan_tracking(options.tracking, options).back().step_pose);
  options.tracking.keep_best_pose = true;
  options.tracking.reach_margin = 1;
  std::vector<IterationPlan> plan = plan_tracking(options.tracking, options);
  ASSERT_EQ(plan.size(), 10u);
  EXPECT_FALSE(plan.back().step_pose);
  EXPECT_EQ(std::count_if(plan.begin(), plan.end(), [](const IterationPlan& p) { return p.step_pose; }), 9);
  widen_reach(plan, options.tracking, {0.0, 0.03});
  EXPECT_NEAR(reach_of(plan, 1e-3, &IterationPlan::translation_learning_rate_scale), 0.03, 1e-12) << "9 steps reach it";
  EXPECT_NEAR(plan[8].translation_learning_rate_scale, 1.0, 1e-12) << "the last step at the configured rate";
}

TEST(PhasePlan, TrackingsStageChecksHaveLossSlotsOfTheirOwn) {
  SlamOptions options;
  options.mapping.first_frame_iterations = 1;
  options.mapping.local_iterations = options.mapping.global_iterations = 1;
  options.tracking.iterations = 12;
  options.tracking.pyramid_level = 2;
  EXPECT_EQ(max_phase_iterations(options), 12u);
  options.tracking.revert_worse_stages = true;
  EXPECT_EQ(max_phase_iterations(options), 14u) << "a check after each of levels 2 and 1";
  options.tracking.pyramid_level = 3;
  options.tracking.schedule.iterations = {5, 5, 5, 5};
  EXPECT_EQ(max_phase_iterations(options), 23u) << "the schedule's four levels: three checks";
  options.tracking.schedule = {};
  options.coarse_to_fine = CoarseToFine::none;
  EXPECT_EQ(max_phase_iterations(options), 12u) << "one stage without coarse-to-fine: nothing to check";
}

TEST(PhasePlan, InconsistentSchedulesAreNamed) {
  LevelSchedule schedule;
  schedule.iterations = {5, 5};
  schedule.colour_weight = {1, 1, 1};
  EXPECT_NE(error_of([&] { plan_phase({10, 2, 1}, schedule, CoarseToFine::pyramid, 16, 4, "tracking.schedule"); })
                .find("tracking.schedule.colour_weight lists 3 levels"),
            std::string::npos);
  schedule.colour_weight.clear();
  schedule.pose_update_interval = {0, 1};
  EXPECT_NE(error_of([&] { plan_phase({10, 2, 1}, schedule, CoarseToFine::pyramid, 16, 4, "tracking.schedule"); })
                .find("pose_update_interval"),
            std::string::npos);
  SlamOptions options;
  options.tracking.pyramid_level = 1;
  options.tracking.schedule.iterations = {5, 5, 5};
  EXPECT_NE(error_of([&] { options.validate(); }).find("tracking.schedule lists 3 levels, more than tracking.pyramid_level"),
            std::string::npos);
}

TEST_F(GpuTest, AScheduledRunFreezesTheDecodersInLocalBaOnly) {
  const io::SyntheticScene scene = test::synthetic_room(32, 24, 4);
  SlamOptions options = test::tiny_options();
  options.tracking.pyramid_level = 1;
  options.tracking.schedule.iterations = {2, 3};
  options.tracking.schedule.translation_learning_rate_scale = {0.5, 1.0};
  options.tracking.border_margin = 2;
  options.tracking.lambda_kl = 0.1;
  options.mapping.pyramid_level = 1;
  options.mapping.keyframe_interval = 4;
  options.mapping.first_frame_iterations = 10;
  options.mapping.local_schedule.iterations = {3};
  options.mapping.local_freeze_decoders = true;
  options.mapping.global_iterations = 0;
  System system(ctx(), options);
  system.process(scene.render(0));
  const field::ParameterStore& store = system.map()->store();
  const std::vector<float> geometry = store.download(field::kGeometryMlp), colour = store.download(field::kColourMlp);
  const std::vector<float> grid = store.download(field::kHashGrid);
  const FrameResult second = system.process(scene.render(1));
  EXPECT_EQ(second.tracking.iterations, 5u);
  EXPECT_EQ(second.local_ba.iterations, 3u);
  EXPECT_EQ(second.global_ba.iterations, 0u);
  EXPECT_EQ(store.download(field::kGeometryMlp), geometry) << "local BA stepped the geometry decoder";
  EXPECT_EQ(store.download(field::kColourMlp), colour) << "local BA stepped the colour decoder";
  EXPECT_NE(store.download(field::kHashGrid), grid) << "local BA left the hash grid alone";
  EXPECT_LT((second.pose.translation() - scene.pose(1).translation()).norm(), 0.05);
}

// System::process maps by decide_mapping with the poses it tracked, measured from the last
// mapped frame: a limit below the room's motion between frames maps every frame, one far above
// it none, and one above a frame's motion maps a frame once motion has built up since the last
// mapped one, never two in a row (were the motion measured from frame 0 instead, every frame
// after the first mapped one would be mapped too).
TEST_F(GpuTest, AFrameIsMappedWhenTheCameraMovedBeyondTheLimitSinceTheLastMappedOne) {
  const uint32_t frames = 9;
  const io::SyntheticScene scene = test::synthetic_room(80, 60, frames);
  double least_step = 1e9, largest_step = 0;
  for (uint32_t i = 1; i < frames; ++i) {
    const double step = (scene.pose(i).translation() - scene.pose(i - 1).translation()).norm();
    least_step = std::min(least_step, step);
    largest_step = std::max(largest_step, step);
  }
  // The room's camera eases in: 5-9 mm a frame here. A frame's tracked step differs from the
  // room's by a few millimetres, so the limit leaves room for that above one step.
  ASSERT_GT(least_step, 0.004);
  const double between = 2.5 * largest_step;
  ASSERT_GT((scene.pose(frames - 1).translation() - scene.pose(0).translation()).norm(), 2 * between)
      << "the motion must build up past the limit within the frames";
  for (const double limit : {least_step / 10, between, 100.0}) {
    SCOPED_TRACE(limit);
    // Between the limits the tracked steps must be as near the room's as the CI settings track
    // (the tiny settings drift by centimetres within these frames).
    const bool ci_settings = limit == between;
    SlamOptions options = ci_settings ? read_options(io::Config::load(configs_folder() / "ci.yaml")) : test::tiny_options();
    if (!ci_settings) options.mapping.first_frame_iterations = 10;
    options.mapping.keyframe_interval = 100;
    options.mapping.interval = 100;
    options.mapping.max_unmapped_translation = limit;
    System system(ctx(), options);
    system.process(scene.render(0));
    std::vector<bool> mapped;
    for (uint32_t i = 1; i < frames; ++i) {
      const FrameResult result = system.process(scene.render(i));
      EXPECT_FALSE(result.keyframe) << i;
      EXPECT_EQ(result.global_ba.iterations > 0, result.mapped) << i;
      mapped.push_back(result.mapped);
    }
    const auto mapped_frames = std::count(mapped.begin(), mapped.end(), true);
    if (ci_settings) {
      EXPECT_GE(mapped_frames, 1);
      for (size_t i = 1; i < mapped.size(); ++i) EXPECT_FALSE(mapped[i - 1] && mapped[i]) << "frames " << i << ", " << i + 1;
    } else {
      EXPECT_EQ(mapped_frames, limit < 1.0 ? frames - 1 : 0);
    }
  }
}

// The TUM settings take the longer schedule after corrections larger than at any ordinary
// frame, the skipped-frames settings after smaller ones; the configurations whose own schedule
// is long, and CI's reduced one, keep it off.
TEST(LargeCorrection, TheTumSettingsReadItAndConfigurationsWithTheirOwnScheduleKeepItOff) {
  for (const auto& [name, translation, rotation_degrees] :
       {std::tuple{"tum/fr1_xyz.yaml", 0.03, 1.5}, std::tuple{"tum/skipped_frames.yaml", 0.015, 1.0}}) {
    SCOPED_TRACE(name);
    const SlamOptions options = read_options(io::Config::load(configs_folder() / name));
    options.validate();
    EXPECT_DOUBLE_EQ(options.tracking.large_correction_translation, translation);
    EXPECT_DOUBLE_EQ(options.tracking.large_correction_rotation_degrees, rotation_degrees);
    EXPECT_EQ(plan_tracking(options.tracking, options, true).size(), 50u);
    EXPECT_EQ(plan_tracking(options.tracking, options, false).size(), 15u);
  }
  for (const char* name : {"tum/large_motion.yaml", "tum/authors_code.yaml", "ci_tum.yaml"}) {
    SCOPED_TRACE(name);
    const SlamOptions options = read_options(io::Config::load(configs_folder() / name));
    options.validate();
    EXPECT_FALSE(options.tracking.large_correction_on());
  }
  io::Config config = io::Config::parse("tracking:\n  large_correction_translation: -0.01\n", "bad.yaml");
  EXPECT_NE(error_of([&] { read_options(config); }).find("tracking.large_correction_translation"), std::string::npos);
  config = io::Config::parse("tracking:\n  large_correction_rotation_degrees: 181\n", "bad.yaml");
  EXPECT_NE(error_of([&] { read_options(config); }).find("tracking.large_correction_rotation_degrees"), std::string::npos);
  config = io::Config::parse("tracking:\n  large_motion_translation: -0.01\n", "bad.yaml");
  EXPECT_NE(error_of([&] { read_options(config); }).find("tracking.large_motion_translation"), std::string::npos);
  config = io::Config::parse("tracking:\n  large_motion_rotation_degrees: 200\n", "bad.yaml");
  EXPECT_NE(error_of([&] { read_options(config); }).find("tracking.large_motion_rotation_degrees"), std::string::npos);
  config = io::Config::parse("tracking:\n  large_correction_schedule:\n    pose_update_interval: [0]\n", "bad.yaml");
  EXPECT_NE(error_of([&] { read_options(config); }).find("tracking.large_correction_schedule.pose_update_interval"),
            std::string::npos);
}

// System::process runs the longer schedule on the first tracked frame, after every frame whose
// correction passed the limit and on every frame whose predicted motion did, and says so in the
// frame's result.
TEST_F(GpuTest, TheFrameAfterALargeCorrectionIsTrackedWithTheLongerSchedule) {
  const uint32_t frames = 5;
  const io::SyntheticScene scene = test::synthetic_room(48, 36, frames);
  for (const bool motion_limit : {false, true}) {
    // Limits below any correction (or any motion of the camera), above every one, and off.
    for (const double limit : {1e-9, 100.0, 0.0}) {
      SCOPED_TRACE(std::string(motion_limit ? "motion " : "correction ") + std::to_string(limit));
      SlamOptions options = test::tiny_options();
      options.mapping.first_frame_iterations = 10;
      (motion_limit ? options.tracking.large_motion_translation : options.tracking.large_correction_translation) = limit;
      options.tracking.large_correction_schedule.iterations = {7};
      System system(ctx(), options);
      system.process(scene.render(0));
      for (uint32_t i = 1; i < frames; ++i) {
        const FrameResult result = system.process(scene.render(i));
        const bool large = limit > 0 && (i == 1 || limit < 1.0);
        EXPECT_EQ(result.tracking_large_correction, large) << i;
        EXPECT_EQ(result.tracking.iterations, large ? 7u : options.tracking.iterations) << i;
        if (limit < 1.0 && limit > 0 && !motion_limit) EXPECT_GT(result.tracking_correction.translation, limit) << i;
      }
    }
  }
}

// Tiles of loss pixels: read from the configuration, refused where a coarse level's rays cannot
// hold one tile, counted in the renderer's patch-major positions, and tracked and mapped with.
TEST_F(GpuTest, TiledLossPixelsAreCheckedSizedAndTrackedWith) {
  io::Config config = io::Config::parse("tracking:\n  loss_tile: 4\nmapping:\n  loss_tile: 2\n", "tiles.yaml");
  const SlamOptions read = read_options(config);
  EXPECT_EQ(read.tracking.loss_tile, 4u);
  EXPECT_EQ(read.mapping.loss_tile, 2u);
  config.set("tracking.loss_tile", "0");
  EXPECT_NE(error_of([&] { read_options(config); }).find("tracking.loss_tile': expected a non-negative integer in [1, 64]"),
            std::string::npos);

  const io::SyntheticScene scene = test::synthetic_room(32, 24, 4);
  SlamOptions options = test::tiny_options();
  options.tracking.pyramid_level = 1;
  options.tracking.loss_tile = 5;  // 13 x 13 rays a tile at level 1
  EXPECT_NE(error_of([&] { options.validate(); })
                .find("tracking.loss_tile (5) needs 169 rays for one tile at pyramid level 1, where an iteration has 128"),
            std::string::npos);
  options.tracking.loss_tile = 4;  // 11 x 11 rays for 16 loss pixels of 5 x 5 rays
  options.validate();
  EXPECT_EQ(options.max_patch_positions(), 400u);
  options.mapping.pyramid_level = 1;
  options.mapping.loss_tile = 2;  // 7 x 7 rays for 4 loss pixels: 5 tiles of 256 rays
  options.mapping.first_frame_iterations = 10;
  EXPECT_EQ(options.max_patch_positions(), 500u);
  System system(ctx(), options);
  system.process(scene.render(0));
  const FrameResult second = system.process(scene.render(1));
  EXPECT_EQ(second.tracking.iterations, 4u);
  EXPECT_TRUE(std::isfinite(second.tracking.last.total()));
  EXPECT_LT((second.pose.translation() - scene.pose(1).translation()).norm(), 0.05);
}

}  // namespace
}  // namespace slaim::slam
