#pragma once
// Mapping (paper Sec. 3.3): the first frame's long initialisation, then per mapping step a local
// BA over the M-1 newest keyframes plus the current frame and a global BA over all keyframes.
// The network steps every iteration; poses step every k_p iterations from accumulated
// gradients; keyframe 0 stays fixed.
#include <functional>
#include <optional>
#include <utility>

#include "slaim/slam/map.hpp"

namespace slaim::slam {

class Mapper {
 public:
  Mapper(Map& map, const MappingOptions& options);

  // Fits the field to keyframe 0 alone (its pose fixed).
  PhaseLosses initialise(const Intrinsics& intrinsics);

  struct StepResult {
    PhaseLosses local, global;
  };
  // One mapping step. `current` is the current frame's pyramid and pose when the frame is not
  // the newest keyframe (its pose is refined by the local BA); keyframe poses are refined in place.
  StepResult step(const Intrinsics& intrinsics, const loss::DevicePyramid* current, Eigen::Isometry3d* current_pose);
  // A step's global BA alone: the global iterations over every keyframe, their poses refined.
  PhaseLosses global_ba(const Intrinsics& intrinsics);

  // Called by step() between its local and its global BA (empty: nothing), so that the system
  // can let tracking use the map's device resources between two phases of a step.
  void set_phase_boundary(std::function<void()> boundary) { phase_boundary_ = std::move(boundary); }

 private:
  // Slots: keyframe i in slot i, the current frame in slot keyframes().size().
  // `iterations` split evenly over the levels unless `schedule` lists its own; with
  // `freeze_decoders` only the hash grid (and the poses) step. Each iteration draws its pixels on
  // the device from the window's pyramids (how many from each frame drawn on the host).
  PhaseLosses run_phase(const Intrinsics& intrinsics, const std::vector<uint32_t>& window, uint32_t iterations,
                        const LevelSchedule& schedule, bool optimise_poses, bool freeze_decoders,
                        const loss::DevicePyramid* current, Eigen::Isometry3d* current_pose, const char* schedule_key,
                        const char* profile_section);

  Map& map_;
  MappingOptions options_;
  std::function<void()> phase_boundary_;
  uint32_t iterations_drawn_ = 0;  // the generator phase of a draw: this count * slots + slot
};

}  // namespace slaim::slam
