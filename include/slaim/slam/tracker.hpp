#pragma once
// Per-frame camera tracking (paper Sec. 3.3): Adam on the 6-vector pose offset with the network
// frozen, the iterations split evenly over the levels of the coarse-to-fine schedule (or as
// its schedule says).
#include <functional>
#include <optional>
#include <utility>
#include <vector>

#include "slaim/loss/device_pyramid.hpp"
#include "slaim/slam/map.hpp"
#include "slaim/slam/schedule.hpp"

namespace slaim::slam {

// Work that a phase's submission runs before the phase (a frame's pyramid build), and the
// semaphores that submission waits for, so that the two take one submission and one host wait.
struct PhasePrologue {
  std::function<void(gpu::Recorder&)> record;
  std::vector<gpu::SemaphoreWait> wait;
};

class Tracker {
 public:
  Tracker(Map& map, const TrackingOptions& options);

  struct Result {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    PhaseLosses losses;
    // The loss of the finest level's first rays at the pose that level started from and again at
    // the last iteration, when that level has two iterations or more: the same rays at two
    // poses, so unlike the losses of different batches or levels they show whether the pose
    // improved. (The last iteration reuses the first one's rays for it.)
    std::optional<std::pair<loss::LossValues, loss::LossValues>> same_rays;
    // revert_worse_stages: per stage above the finest, coarsest first, its first rays' loss at
    // the stage's start pose and at its end pose (the lower one's pose went on).
    std::vector<std::pair<loss::LossValues, loss::LossValues>> stage_checks;
    // keep_best_pose: the lowest loss of the finest level, the one of the pose returned.
    std::optional<double> kept_loss;
    PoseCorrection correction;  // how far the pose returned is from `initial`
    ReachBoost reach_boost;     // tracking.reach_margin's factors at the first pose step
    // Whether tracking made the pose worse: the loss on the same rays rose by more than
    // `allowed_rise` (a fraction). A pose that converged at the coarse levels moves the finest
    // level's loss up or down by a few per cent, so "did not fall" alone is no sign of failure.
    bool loss_rose(double allowed_rise) const {
      return same_rays && same_rays->second.total() > same_rays->first.total() * (1 + allowed_rise);
    }
  };
  // Refines `initial` (camera-to-world) against the frame's pyramid on the device. The loss
  // pixels are drawn on the device from the generator at (options seed, phase, iteration), so
  // the phase's recording holds no host data; `phase` (the frame's index) keeps draws apart.
  // `prologue`, when given, is recorded first into the phase's submission (the pyramid it
  // builds may be `pyramid`). `expected`: the correction the phase should be able to reach
  // (tracking.reach_margin; the previous frame's). `large_correction`: run
  // tracking.large_correction_schedule (when it is on) in place of tracking.schedule.
  Result track(const loss::DevicePyramid& pyramid, const Intrinsics& intrinsics, const Eigen::Isometry3d& initial,
               uint32_t phase, const PhasePrologue* prologue = nullptr, const PoseCorrection& expected = {},
               bool large_correction = false);

 private:
  Map& map_;
  TrackingOptions options_;
  // keep_best_pose and revert_worse_stages: the lowest loss, then the pose offset it was
  // evaluated at (the stages' checks are over before the finest level's keeping starts)
  gpu::Buffer best_pose_;
  gpu::BufferRange kept_pose_offset() const;  // the pose offset part of best_pose_
  // The loss pixels of an iteration of `step`'s level from the generator's draw `draw` of `phase`.
  loss::PatchDraw patch_draw(const IterationPlan& step, uint32_t draw, uint32_t phase) const;
};

}  // namespace slaim::slam
