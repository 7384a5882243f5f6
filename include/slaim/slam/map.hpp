#pragma once
// The state tracking and mapping share: the neural field and its parameter store, the
// renderer, the occupancy grid and the keyframes with their ground-truth pyramids (on the
// device, where mapping draws its pixels).
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "slaim/field/adam.hpp"
#include "slaim/field/neural_field.hpp"
#include "slaim/field/parameter_store.hpp"
#include "slaim/gpu/context.hpp"
#include "slaim/gpu/primitives.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/loss/device_pyramid.hpp"
#include "slaim/loss/pyramid.hpp"
#include "slaim/render/field_iteration.hpp"
#include "slaim/render/renderer.hpp"
#include "slaim/slam/options.hpp"
#include "slaim/slam/schedule.hpp"
#include "slaim/slam/se3.hpp"

namespace slaim::slam {

struct Keyframe {
  uint32_t frame_index = 0;
  double timestamp = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // camera-to-world, refined by BA
  std::unique_ptr<loss::DevicePyramid> pyramid;            // null once released to stay within the budget
  bool optimised() const { return pyramid != nullptr; }
};

// The box of a frame's back-projected depth seen from `pose`, grown by `margin` metres.
render::SceneBox scene_box_from_depth(const Frame& frame, const Eigen::Isometry3d& pose, double margin);
// The field's settings for a box: finest_resolution = box side / cell size (at least the base).
field::FieldConfig field_config_for_box(field::FieldConfig config, const render::SceneBox& box, double cell_size);

// The pose groups: offsets of 6 floats (rotation omega, translation tau) per keyframe slot,
// the current frame in the slot after the last keyframe, and the tracked frame's offset.
inline constexpr field::ParameterGroup kPoseOffsets{"pose_offsets"};
inline constexpr field::ParameterGroup kTrackingPose{"tracking_pose"};

// The most iterations one tracking or mapping phase runs (tracking's stage checks included):
// the renderer keeps a loss slot for each, so that a phase is one submission.
uint32_t max_phase_iterations(const SlamOptions& options);

// Adam for 6-vector pose offsets: one block per slot, rotation and translation at their own
// learning rates, no regularisation.
field::AdamSettings pose_adam_settings(double rotation_learning_rate, double translation_learning_rate);

// Losses of one phase: the first and last iteration's.
struct PhaseLosses {
  loss::LossValues first, last;
  uint32_t iterations = 0;
  // Whether every parameter of the map (field and poses) was finite at the end of the phase.
  bool parameters_finite = true;
};

class Map {
 public:
  // The store holds the field groups and the pose groups; the optimiser steps them with the
  // options' network and pose learning rates (kPoseOffsets: mapping, kTrackingPose: tracking).
  Map(gpu::Context& context, const SlamOptions& options, const render::SceneBox& box);

  const SlamOptions& options() const { return options_; }
  const render::SceneBox& box() const { return box_; }
  gpu::Context& context() { return context_; }
  field::ParameterStore& store() { return store_; }
  const field::ParameterStore& store() const { return store_; }
  field::Adam& adam() { return adam_; }
  field::NeuralField& field() { return field_; }
  render::Renderer& renderer() { return renderer_; }
  render::FieldIteration& iteration() { return iteration_; }
  render::OccupancyGrid& occupancy() { return occupancy_; }
  const render::OccupancyGrid& occupancy() const { return occupancy_; }
  gpu::Recorder& recorder() { return recorder_; }
  std::mt19937& rng() { return rng_; }

  std::vector<Keyframe>& keyframes() { return keyframes_; }
  const std::vector<Keyframe>& keyframes() const { return keyframes_; }
  uint32_t max_slots() const { return max_slots_; }
  // Adds a keyframe (marking the occupancy grid) with its pyramid, already built or copied on the
  // device (null: a keyframe that stays out of the optimisation); releases older pyramids beyond
  // the budget.
  void add_keyframe(const Frame& frame, const Eigen::Isometry3d& pose, std::unique_ptr<loss::DevicePyramid> pyramid);
  // Forces the cells around a frame's depth occupied (and, with density updates, marks its
  // frustum seen) and brings the device grid up to date.
  void mark_observed(const Frame& frame, const Eigen::Isometry3d& pose);
  // render.occupancy_update_interval > 0: mapping iterations update the grid from their samples.
  bool density_driven_occupancy() const;
  // Records the occupancy update from the samples and densities of the iteration just recorded.
  void record_occupancy_update(gpu::Recorder& recorder);
  // Device bytes the keyframes' pyramids hold (mapping.keyframe_memory_mb bounds them).
  size_t keyframe_bytes() const;
  uint32_t occupancy_dilation() const;

  // Numerical health: records the sum of each parameter group (a NaN or an infinity anywhere
  // makes its sum non-finite) into the recording, so that it is read back with the phase's
  // losses; parameters_finite() reads the sums of the last such recording once it finished.
  void record_parameter_check(gpu::Recorder& recorder);
  bool parameters_finite() const;

  // What is recorded next follows one planned iteration: its active hash-grid levels and its
  // loss weights (with the phase's KL weight); end_planned_phase() restores every grid level and
  // the loss options' weights.
  void apply_iteration(const IterationPlan& step, double lambda_kl);
  void end_planned_phase();
  // The schedule level of iteration i of n over levels top..0.
  static uint32_t schedule_level(uint32_t i, uint32_t n, uint32_t top);

 private:
  gpu::Context& context_;
  SlamOptions options_;
  render::SceneBox box_;
  uint32_t max_slots_;
  field::ParameterStore store_;
  field::Adam adam_;
  field::NeuralField field_;
  render::Renderer renderer_;
  render::FieldIteration iteration_;
  render::OccupancyGrid occupancy_;
  gpu::Recorder recorder_;
  gpu::Primitives primitives_;
  gpu::Buffer parameter_sums_, parameter_sum_scratch_;  // one sum per group, binding-aligned
  std::mt19937 rng_;
  std::vector<Keyframe> keyframes_;
};

}  // namespace slaim::slam
