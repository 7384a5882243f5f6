#include "slaim/slam/mapper.hpp"

#include <algorithm>
#include <array>
#include <span>

#include "slaim/slam/schedule.hpp"

namespace slaim::slam {
namespace {
// Mapping draws its pixels from the same counter-based generator as tracking, with the seed
// moved so that the two never draw the same pixels.
constexpr uint32_t kMappingDrawStream = 0x6d617070u;
}  // namespace

Mapper::Mapper(Map& map, const MappingOptions& options) : map_(map), options_(options) {}

PhaseLosses Mapper::initialise(const Intrinsics& intrinsics) {
  return run_phase(intrinsics, {0}, options_.first_frame_iterations, LevelSchedule{}, false, false, nullptr, nullptr,
                   "mapping.first_frame_iterations", "first frame mapping");
}

Mapper::StepResult Mapper::step(const Intrinsics& intrinsics, const loss::DevicePyramid* current,
                                Eigen::Isometry3d* current_pose) {
  const auto& keyframes = map_.keyframes();
  const uint32_t count = static_cast<uint32_t>(keyframes.size());
  StepResult result;
  const uint32_t local_iterations = scheduled_iterations(options_.local_iterations, options_.local_schedule);
  const uint32_t global_iterations = scheduled_iterations(options_.global_iterations, options_.global_schedule);
  if (local_iterations > 0) {
    // The M-1 newest keyframes plus the current frame (which may be the newest keyframe).
    std::vector<uint32_t> window;
    const uint32_t from_keyframes = current ? options_.local_window - 1 : options_.local_window;
    for (uint32_t k = count > from_keyframes ? count - from_keyframes : 0; k < count; ++k)
      if (keyframes[k].optimised()) window.push_back(k);
    if (current) window.push_back(count);
    result.local = run_phase(intrinsics, window, options_.local_iterations, options_.local_schedule, true,
                             options_.local_freeze_decoders, current, current_pose, "mapping.local_schedule", "local BA");
  }
  if (phase_boundary_ && local_iterations > 0 && global_iterations > 0) phase_boundary_();
  if (global_iterations > 0) result.global = global_ba(intrinsics);
  return result;
}

PhaseLosses Mapper::global_ba(const Intrinsics& intrinsics) {
  const auto& keyframes = map_.keyframes();
  std::vector<uint32_t> window;
  for (uint32_t k = 0; k < keyframes.size(); ++k)
    if (keyframes[k].optimised()) window.push_back(k);
  return run_phase(intrinsics, window, options_.global_iterations, options_.global_schedule, true, false, nullptr,
                   nullptr, "mapping.global_schedule", "global BA");
}

PhaseLosses Mapper::run_phase(const Intrinsics& intrinsics, const std::vector<uint32_t>& window, uint32_t iterations,
                              const LevelSchedule& schedule, bool optimise_poses, bool freeze_decoders,
                              const loss::DevicePyramid* current, Eigen::Isometry3d* current_pose,
                              const char* schedule_key, const char* profile_section) {
  PhaseLosses result;
  const SlamOptions& options = map_.options();
  // Poses from the ground truth are the given ones: only the map is fitted to them.
  optimise_poses = optimise_poses && options.poses == PoseSource::tracked;
  const std::vector<IterationPlan> plan = plan_phase(
      {iterations, options.coarse_to_fine == CoarseToFine::none ? 0 : options_.pyramid_level,
       options_.pose_update_interval, options_.rays},
      schedule, options.coarse_to_fine, map_.field().config().grid.levels, options.max_grid_level_step, schedule_key);
  if (window.empty() || plan.empty()) return result;
  auto& keyframes = map_.keyframes();
  auto& store = map_.store();
  auto& adam = map_.adam();
  auto& renderer = map_.renderer();
  auto& recorder = map_.recorder();
  const uint32_t current_slot = static_cast<uint32_t>(keyframes.size());
  const uint32_t slots = *std::max_element(window.begin(), window.end()) + 1;
  auto pyramid_of = [&](uint32_t slot) { return slot == current_slot ? current : keyframes[slot].pyramid.get(); };
  auto pose_of = [&](uint32_t slot) -> Eigen::Isometry3d& {
    return slot == current_slot ? *current_pose : keyframes[slot].pose;
  };
  std::vector<const loss::DevicePyramid*> pyramids(slots, nullptr);
  std::vector<bool> active(slots, false);
  for (uint32_t slot : window) {
    pyramids[slot] = pyramid_of(slot);
    renderer.set_base_pose(slot, pose_of(slot));
    active[slot] = optimise_poses && slot != 0;  // keyframe 0 anchors the world
  }
  const std::vector<float> zero_offsets(store.count(kPoseOffsets), 0.0f);
  store.upload(kPoseOffsets, zero_offsets);
  adam.reset(kPoseOffsets);
  if (optimise_poses) adam.set_active_blocks(kPoseOffsets, active);
  std::uniform_int_distribution<size_t> pick(0, window.size() - 1);
  const double lambda_kl = options_.lambda_kl.value_or(options.loss.lambda_kl);
  const std::array<field::ParameterGroup, 1> grid_only{field::kHashGrid};
  const std::span<const field::ParameterGroup> stepped =
      freeze_decoders ? std::span<const field::ParameterGroup>(grid_only) : std::span<const field::ParameterGroup>(field::kFieldGroups);
  const field::ParameterGradients trained =
      freeze_decoders ? field::ParameterGradients::hash_grid : field::ParameterGradients::compute;
  bool zero_pose_gradients = true;
  // The whole phase is one recording: each iteration uploads its batch at its point of the
  // recording and sums its losses into its own slot, read once after the submission.
  recorder.set_profile_section(profile_section);
  recorder.begin();
  for (uint32_t i = 0; i < plan.size(); ++i) {
    const IterationPlan& step = plan[i];
    map_.apply_iteration(step, lambda_kl);
    if (optimise_poses)
      adam.set_learning_rates(kPoseOffsets,
                              static_cast<float>(options_.rotation_learning_rate * step.rotation_learning_rate_scale),
                              static_cast<float>(options_.translation_learning_rate * step.translation_learning_rate_scale));
    const loss::TileLayout layout = loss::tile_layout(step.loss_level, step.loss_level > 0 ? options_.loss_tile : 1);
    const uint32_t tiles = layout.tiles_for(step.rays);
    std::vector<uint32_t> per_slot(slots, 0);
    for (uint32_t t = 0; t < tiles; ++t) ++per_slot[window[pick(map_.rng())]];
    std::vector<render::Renderer::SlotDraw> draws;
    for (uint32_t slot = 0; slot < slots; ++slot)
      if (per_slot[slot] > 0)
        draws.push_back({pyramids[slot],
                         {step.loss_level, per_slot[slot] * layout.patches_per_tile(), 0,
                          static_cast<uint32_t>(options.seed) ^ kMappingDrawStream,
                          iterations_drawn_ * map_.max_slots() + slot, slot, layout.tile}});
    ++iterations_drawn_;
    renderer.set_device_batch(recorder, draws, intrinsics);
    // Only the stepped groups get gradients: a backward pass under fixed decoders adds none to them.
    for (field::ParameterGroup group : stepped) store.record_zero_gradients(recorder, group);
    if (optimise_poses && zero_pose_gradients) store.record_zero_gradients(recorder, kPoseOffsets);
    zero_pose_gradients = false;
    std::optional<gpu::BufferRange> pose_gradients;
    if (optimise_poses) pose_gradients = store.gradients(kPoseOffsets);
    map_.iteration().record(recorder, store.parameters(kPoseOffsets), map_.occupancy(), trained, pose_gradients, i);
    const uint32_t update_interval = options.render.occupancy_update_interval;
    if (update_interval > 0 && (i + 1) % update_interval == 0) map_.record_occupancy_update(recorder);
    adam.record_step(recorder, stepped);
    // Poses step from the gradients accumulated since their last step.
    if (optimise_poses && step.step_pose) {
      adam.record_step(recorder, kPoseOffsets);
      zero_pose_gradients = true;
    }
  }
  map_.record_parameter_check(recorder);
  recorder.submit_and_wait();
  result.parameters_finite = map_.parameters_finite();
  const std::vector<loss::LossValues> losses = renderer.read_losses_of_slots(static_cast<uint32_t>(plan.size()));
  result.first = losses.front();
  result.last = losses.back();
  result.iterations = static_cast<uint32_t>(plan.size());
  map_.end_planned_phase();
  if (optimise_poses) {
    // Fold the offsets into the poses so that the next phase starts from zero offsets.
    const std::vector<float> offsets = store.download(kPoseOffsets);
    for (uint32_t slot : window) {
      const float* o = &offsets[6 * slot];
      pose_of(slot) = apply_offset(pose_of(slot), {o[0], o[1], o[2], o[3], o[4], o[5]});
      renderer.set_base_pose(slot, pose_of(slot));
    }
    store.upload(kPoseOffsets, zero_offsets);
  }
  return result;
}

}  // namespace slaim::slam
