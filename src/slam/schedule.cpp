#include "slaim/slam/schedule.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "slaim/slam/map.hpp"

namespace slaim::slam {
namespace {

template <class T>
void check_length(const std::vector<T>& list, const char* name, uint32_t& levels, const std::string& key) {
  if (list.empty()) return;
  if (levels == 0) levels = static_cast<uint32_t>(list.size());
  if (list.size() != levels)
    throw std::invalid_argument(key + "." + name + " lists " + std::to_string(list.size()) +
                                " levels where the schedule's other lists have " + std::to_string(levels) +
                                ": give one value per pyramid level, coarsest first");
}

// The entry of `list` for stage `stage` of a schedule of `levels` levels listed coarsest first.
template <class T>
T at_stage(const std::vector<T>& list, uint32_t stage, T otherwise) {
  return list.empty() ? otherwise : list[list.size() - 1 - stage];
}

// Whether a pose offset passes either limit; a limit of 0 is off.
bool exceeds(const PoseCorrection& offset, double translation_limit, double rotation_limit_degrees) {
  return (translation_limit > 0 && offset.translation > translation_limit) ||
         (rotation_limit_degrees > 0 && offset.rotation * 180.0 / M_PI > rotation_limit_degrees);
}

}  // namespace

MappingDecision decide_mapping(const MappingOptions& mapping, uint32_t index, bool usable, const Eigen::Isometry3d& pose,
                               const Eigen::Isometry3d& last_mapped) {
  MappingDecision decision;
  if (!usable) return decision;
  const bool moved =
      exceeds(motion_between(last_mapped, pose), mapping.max_unmapped_translation, mapping.max_unmapped_rotation_degrees);
  decision.keyframe = index % mapping.keyframe_interval == 0;
  decision.mapped = decision.keyframe || index % mapping.interval == 0 || moved;
  return decision;
}

std::vector<IterationPlan> plan_tracking(const TrackingOptions& tracking, const SlamOptions& options,
                                         bool large_correction) {
  const bool large = large_correction && tracking.large_correction_on();
  std::vector<IterationPlan> plan =
      plan_phase({tracking.iterations, options.coarse_to_fine == CoarseToFine::none ? 0 : tracking.pyramid_level, 1,
                  tracking.rays},
                 large ? tracking.large_correction_schedule : tracking.schedule, options.coarse_to_fine,
                 options.field.grid.levels, options.max_grid_level_step,
                 large ? "tracking.large_correction_schedule" : "tracking.schedule");
  // keep_best_pose: the last iteration evaluates a pose of the finest stage and does not step.
  if (tracking.keep_best_pose &&
      std::any_of(plan.begin(), plan.end(), [](const IterationPlan& p) { return p.stage == 0; }))
    plan.back().step_pose = false;
  return plan;
}

PoseCorrection motion_between(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to) {
  const Eigen::Isometry3d step = from.inverse() * to;
  return {Eigen::AngleAxisd(step.linear()).angle(), step.translation().norm()};
}

bool tracks_with_large_correction_schedule(const TrackingOptions& tracking, const std::optional<PoseCorrection>& previous,
                                           const std::optional<PoseCorrection>& predicted_motion) {
  if (!tracking.large_correction_on()) return false;
  if (!previous) return true;
  return exceeds(*previous, tracking.large_correction_translation, tracking.large_correction_rotation_degrees) ||
         (predicted_motion &&
          exceeds(*predicted_motion, tracking.large_motion_translation, tracking.large_motion_rotation_degrees));
}

ReachBoost widen_reach(std::vector<IterationPlan>& plan, const TrackingOptions& tracking,
                       const PoseCorrection& expected) {
  ReachBoost boost;
  if (tracking.reach_margin <= 0) return boost;
  const size_t steps = std::count_if(plan.begin(), plan.end(), [](const IterationPlan& p) { return p.step_pose; });
  if (steps == 0) return boost;
  // The share of the boost left at pose step k: 1 at the first, 0 at the last.
  auto falling = [&](size_t k) { return steps == 1 ? 1.0 : 1.0 - static_cast<double>(k) / (steps - 1); };
  // reach(b) = plain + (b - 1) * boostable, over the steps' learning rates.
  auto boost_for = [&](double learning_rate, double IterationPlan::*scale, double correction) {
    double plain = 0, boostable = 0;
    size_t k = 0;
    for (const IterationPlan& p : plan) {
      if (!p.step_pose) continue;
      plain += learning_rate * (p.*scale);
      boostable += learning_rate * (p.*scale) * falling(k++);
    }
    const double wanted = tracking.reach_margin * correction;
    if (!(boostable > 0) || !(wanted > plain)) return 1.0;
    return std::min(1.0 + (wanted - plain) / boostable, tracking.max_reach_boost);
  };
  boost.rotation =
      boost_for(tracking.rotation_learning_rate, &IterationPlan::rotation_learning_rate_scale, expected.rotation);
  boost.translation =
      boost_for(tracking.translation_learning_rate, &IterationPlan::translation_learning_rate_scale, expected.translation);
  // An iteration that only accumulates gradients takes the factor of the step it feeds.
  size_t k = 0;
  for (IterationPlan& p : plan) {
    const double share = falling(std::min(k, steps - 1));
    p.rotation_learning_rate_scale *= 1.0 + (boost.rotation - 1.0) * share;
    p.translation_learning_rate_scale *= 1.0 + (boost.translation - 1.0) * share;
    if (p.step_pose) ++k;
  }
  return boost;
}

bool ends_coarse_stage(const std::vector<IterationPlan>& plan, size_t i) {
  return plan[i].stage > 0 && i + 1 < plan.size() && plan[i + 1].stage != plan[i].stage;
}

uint32_t scheduled_iterations(uint32_t even, const LevelSchedule& schedule) {
  return schedule.iterations.empty() ? even
                                     : std::accumulate(schedule.iterations.begin(), schedule.iterations.end(), 0u);
}

uint32_t schedule_levels(const LevelSchedule& s, const std::string& key) {
  uint32_t levels = 0;
  check_length(s.iterations, "iterations", levels, key);
  check_length(s.max_grid_fraction, "max_grid_fraction", levels, key);
  check_length(s.rotation_learning_rate_scale, "rotation_learning_rate_scale", levels, key);
  check_length(s.translation_learning_rate_scale, "translation_learning_rate_scale", levels, key);
  check_length(s.colour_weight, "colour_weight", levels, key);
  check_length(s.depth_weight, "depth_weight", levels, key);
  check_length(s.kl_weight, "kl_weight", levels, key);
  check_length(s.rays, "rays", levels, key);
  check_length(s.pose_update_interval, "pose_update_interval", levels, key);
  if (levels > 4)
    throw std::invalid_argument(key + " lists " + std::to_string(levels) + " levels; at most 4 (pyramid levels 3..0)");
  for (double f : s.max_grid_fraction)
    if (!(f > 0 && f <= 1)) throw std::invalid_argument(key + ".max_grid_fraction: each value must be in (0, 1]");
  for (uint32_t k : s.pose_update_interval)
    if (k == 0) throw std::invalid_argument(key + ".pose_update_interval: each value must be at least 1");
  return levels;
}

std::vector<IterationPlan> plan_phase(const PhaseShape& shape, const LevelSchedule& schedule, CoarseToFine mode,
                                      uint32_t grid_levels, uint32_t max_grid_level_step, const std::string& key) {
  const uint32_t listed = schedule_levels(schedule, key);
  const uint32_t top = listed ? listed - 1 : shape.pyramid_level;
  // Iterations per stage, coarsest first.
  std::vector<uint32_t> per_stage(top + 1, 0);
  if (!schedule.iterations.empty()) {
    per_stage = schedule.iterations;
  } else {
    for (uint32_t i = 0; i < shape.iterations; ++i) ++per_stage[top - Map::schedule_level(i, shape.iterations, top)];
  }
  std::vector<IterationPlan> plan;
  for (uint32_t index = 0; index <= top; ++index) {
    const uint32_t stage = top - index;
    const uint32_t interval = at_stage(schedule.pose_update_interval, stage, shape.pose_update_interval);
    for (uint32_t j = 0; j < per_stage[index]; ++j) {
      IterationPlan p;
      p.stage = stage;
      p.loss_level = mode == CoarseToFine::pyramid ? stage : 0;
      uint32_t active = grid_levels;
      if (mode != CoarseToFine::none && !schedule.max_grid_fraction.empty()) {
        const double fraction = at_stage(schedule.max_grid_fraction, stage, 1.0);
        active = static_cast<uint32_t>(std::ceil(fraction * grid_levels - 1e-9));
      } else if (mode == CoarseToFine::max_grid) {
        const uint32_t drop = stage * max_grid_level_step;
        active = drop >= grid_levels ? 1 : grid_levels - drop;
      }
      p.active_grid_levels = std::clamp(active, 1u, grid_levels);
      p.rotation_learning_rate_scale = at_stage(schedule.rotation_learning_rate_scale, stage, 1.0);
      p.translation_learning_rate_scale = at_stage(schedule.translation_learning_rate_scale, stage, 1.0);
      p.colour_weight = at_stage(schedule.colour_weight, stage, 1.0);
      p.depth_weight = at_stage(schedule.depth_weight, stage, 1.0);
      p.kl_weight = at_stage(schedule.kl_weight, stage, 1.0);
      p.rays = at_stage(schedule.rays, stage, shape.rays);
      if (schedule.pose_update_interval.empty())
        // The paper's k_p counts over the whole phase.
        p.step_pose = (plan.size() + 1) % interval == 0;
      else
        // Per level: a level's accumulated gradients do not carry into the next one.
        p.step_pose = (j + 1) % interval == 0 || j + 1 == per_stage[index];
      plan.push_back(p);
    }
  }
  if (!plan.empty()) plan.back().step_pose = true;
  return plan;
}

}  // namespace slaim::slam
