#pragma once
// The coarse-to-fine schedule of one tracking or mapping phase, iteration by iteration: which
// pyramid level the loss compares at, how many hash-grid levels are active, the learning-rate
// and loss-weight factors, and when the pose steps. The paper splits a phase's iterations
// evenly over the levels; the authors' code gives every level its own iterations and factors
// (LevelSchedule). Also which frames are mapped (decide_mapping).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "slaim/slam/options.hpp"

namespace slaim::slam {

// Which frames are mapped: a keyframe every mapping.keyframe_interval-th frame, a mapping step
// on every keyframe, every mapping.interval-th frame, and every frame tracked farther from the
// last mapped frame's tracked pose (`last_mapped`) than mapping.max_unmapped_translation or
// mapping.max_unmapped_rotation_degrees. `usable`: the frame has depth enough to map.
struct MappingDecision {
  bool keyframe = false, mapped = false;
};
MappingDecision decide_mapping(const MappingOptions& mapping, uint32_t index, bool usable, const Eigen::Isometry3d& pose,
                               const Eigen::Isometry3d& last_mapped);

struct IterationPlan {
  uint32_t stage = 0;               // coarse-to-fine level of the schedule, top..0
  uint32_t loss_level = 0;          // pyramid level of the loss
  uint32_t active_grid_levels = 0;  // hash-grid levels that contribute, coarsest first
  double rotation_learning_rate_scale = 1, translation_learning_rate_scale = 1;
  double colour_weight = 1, depth_weight = 1, kl_weight = 1;
  bool step_pose = true;  // the pose steps from the gradients accumulated since its last step
  uint32_t rays = 0;      // rays this iteration renders
};

struct PhaseShape {
  uint32_t iterations = 0;             // without LevelSchedule::iterations: split evenly over the levels
  uint32_t pyramid_level = 0;          // the coarsest level without a LevelSchedule
  uint32_t pose_update_interval = 1;   // without LevelSchedule::pose_update_interval, counted over the phase
  uint32_t rays = 0;                   // without LevelSchedule::rays
};

// One entry per iteration. `key` names the schedule in errors (say "tracking.schedule").
// Throws std::invalid_argument when the schedule's lists differ in length or a value is out of
// range.
std::vector<IterationPlan> plan_phase(const PhaseShape& shape, const LevelSchedule& schedule, CoarseToFine mode,
                                      uint32_t grid_levels, uint32_t max_grid_level_step, const std::string& key);

// Tracking's plan with `tracking`'s iterations, schedule and rays (none: one level); with
// keep_best_pose its last iteration does not step the pose. `large_correction`: with
// tracking.large_correction_schedule in place of tracking.schedule.
std::vector<IterationPlan> plan_tracking(const TrackingOptions& tracking, const SlamOptions& options,
                                         bool large_correction = false);

// How far tracking moved a pose from its prediction, by the largest coordinate of its pose
// offset: radians of the rotation vector, metres of the translation. An Adam step moves each
// coordinate by about its learning rate, so the largest coordinate is what a phase must reach.
struct PoseCorrection {
  double rotation = 0, translation = 0;
};

// How far a pose is from another: the distance (metres) and the angle (radians) between them.
PoseCorrection motion_between(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to);

// Whether a frame is tracked with tracking.large_correction_schedule (when it is on): the
// previous tracked frame's correction exceeds either large_correction limit, or there is none
// (`previous` absent: the first frame tracked, which has no velocity to predict from), or the
// predicted motion (`predicted_motion`, as motion_between measures it; absent before two frames)
// exceeds either large_motion limit.
bool tracks_with_large_correction_schedule(const TrackingOptions& tracking, const std::optional<PoseCorrection>& previous,
                                           const std::optional<PoseCorrection>& predicted_motion = std::nullopt);

// The factors tracking.reach_margin put on a phase's learning rates at its first pose step.
struct ReachBoost {
  double rotation = 1, translation = 1;
};

// The reach of a tracking phase is the sum of its pose steps' learning rates. With
// tracking.reach_margin > 0, when that sum is below reach_margin times `expected` (the previous
// frame's correction), the learning rates of `plan` are raised by a factor that falls linearly
// over the pose steps from the returned boost at the first to 1 at the last, so the phase
// reaches that far and its last steps keep the configured precision. The boost is at most
// tracking.max_reach_boost; rotation and translation are boosted apart.
ReachBoost widen_reach(std::vector<IterationPlan>& plan, const TrackingOptions& tracking, const PoseCorrection& expected);

// Whether iteration i of `plan` ends a stage above the finest: tracking's revert_worse_stages
// checks the stage there.
bool ends_coarse_stage(const std::vector<IterationPlan>& plan, size_t i);

// The iterations of a phase: the schedule's per-level iterations summed when it lists them,
// else `even` (split evenly over the levels).
uint32_t scheduled_iterations(uint32_t even, const LevelSchedule& schedule);

// The number of levels a schedule lists (0 when it lists none), after checking that every
// list it gives has that length.
uint32_t schedule_levels(const LevelSchedule& schedule, const std::string& key);

}  // namespace slaim::slam
