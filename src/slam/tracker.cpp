#include "slaim/slam/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace slaim::slam {

Tracker::Tracker(Map& map, const TrackingOptions& options)
    : map_(map), options_(options), best_pose_(map.context(), 7 * sizeof(float), "best tracking pose") {}

gpu::BufferRange Tracker::kept_pose_offset() const { return best_pose_.range(sizeof(float), 6 * sizeof(float)); }

namespace {
// Iterations a phase may have before two phases' draws could meet (phase * this + iteration).
constexpr uint32_t kDrawsPerPhase = 1u << 10;

PoseCorrection largest_coordinates(const std::vector<float>& offset) {
  auto largest = [&](size_t first) {
    return std::max({std::abs(double(offset[first])), std::abs(double(offset[first + 1])), std::abs(double(offset[first + 2]))});
  };
  return {largest(0), largest(3)};
}
}  // namespace

loss::PatchDraw Tracker::patch_draw(const IterationPlan& step, uint32_t draw, uint32_t phase) const {
  const loss::TileLayout layout = loss::tile_layout(step.loss_level, step.loss_level > 0 ? options_.loss_tile : 1);
  return {step.loss_level,
          layout.tiles_for(step.rays) * layout.patches_per_tile(),
          options_.border_margin,
          static_cast<uint32_t>(map_.options().seed),
          phase * kDrawsPerPhase + draw,
          0,
          layout.tile};
}

Tracker::Result Tracker::track(const loss::DevicePyramid& pyramid, const Intrinsics& intrinsics,
                               const Eigen::Isometry3d& initial, uint32_t phase, const PhasePrologue* prologue,
                               const PoseCorrection& expected, bool large_correction) {
  auto& store = map_.store();
  auto& adam = map_.adam();
  auto& renderer = map_.renderer();
  auto& recorder = map_.recorder();
  const SlamOptions& options = map_.options();
  renderer.set_base_pose(0, initial);
  store.upload(kTrackingPose, std::vector<float>(6, 0.0f));
  adam.reset(kTrackingPose);
  adam.set_epsilon(kTrackingPose, static_cast<float>(options_.adam_epsilon));
  std::vector<IterationPlan> plan = plan_tracking(options_, options, large_correction);
  Result result;
  result.reach_boost = widen_reach(plan, options_, expected);
  const uint32_t n = static_cast<uint32_t>(plan.size());
  if (n > kDrawsPerPhase)
    throw std::invalid_argument("tracking plans " + std::to_string(n) + " iterations; at most " +
                                std::to_string(kDrawsPerPhase) + " are supported");
  // The first iteration of the finest schedule level, whose rays the last iteration reuses.
  uint32_t finest_first = n;
  for (uint32_t i = 0; i < n; ++i)
    if (plan[i].stage == 0) {
      finest_first = i;
      break;
    }
  const bool compare = finest_first + 1 < n;
  const double lambda_kl = options_.lambda_kl.value_or(options.loss.lambda_kl);
  bool zero_gradients = true;
  const bool keep_best = options_.keep_best_pose && finest_first < n;
  // The whole phase is one recording: each iteration draws its batch on the device at its point
  // of the recording and sums its losses into its own slot, read once after the submission.
  // revert_worse_stages: each check's loss goes to a slot past the iterations'.
  uint32_t stage_start = 0;
  std::vector<std::pair<uint32_t, uint32_t>> check_slots;  // (stage start's slot, check's slot)
  recorder.set_profile_section("tracking");
  recorder.begin();
  if (prologue && prologue->record) prologue->record(recorder);
  for (uint32_t i = 0; i < n; ++i) {
    const IterationPlan& step = plan[i];
    map_.apply_iteration(step, lambda_kl);
    adam.set_learning_rates(kTrackingPose,
                            static_cast<float>(options_.rotation_learning_rate * step.rotation_learning_rate_scale),
                            static_cast<float>(options_.translation_learning_rate * step.translation_learning_rate_scale));
    // The last iteration draws the finest level's first pixels again.
    const loss::PatchDraw pixels = patch_draw(step, compare && i + 1 == n ? finest_first : i, phase);
    if (i == 0 || plan[i - 1].stage != step.stage) stage_start = i;
    const bool last = i + 1 == n;
    // The same-rays iteration evaluates the kept pose, which is then the phase's result.
    const bool evaluates_kept = keep_best && compare && last;
    if (evaluates_kept) recorder.copy(kept_pose_offset(), store.parameters(kTrackingPose));
    renderer.set_device_batch(recorder, pyramid, pixels, intrinsics);
    if (zero_gradients) store.record_zero_gradients(recorder, kTrackingPose);
    // The network stays fixed: no parameter gradients, no field step.
    map_.iteration().record(recorder, store.parameters(kTrackingPose), map_.occupancy(), field::ParameterGradients::skip,
                            store.gradients(kTrackingPose), i);
    const bool checks_stage = options_.revert_worse_stages && step.stage > 0;
    if (checks_stage && stage_start == i)
      renderer.record_keep_lowest_loss(recorder, i, store.parameters(kTrackingPose), 6, best_pose_, true);
    if (keep_best && step.stage == 0 && !evaluates_kept)
      renderer.record_keep_lowest_loss(recorder, i, store.parameters(kTrackingPose), 6, best_pose_, i == finest_first);
    if (step.step_pose) adam.record_step(recorder, kTrackingPose);
    zero_gradients = step.step_pose;
    if (options_.revert_worse_stages && ends_coarse_stage(plan, i)) {
      // The stage's end pose on its first rays; the lower of the two losses' pose goes on.
      const uint32_t slot = n + static_cast<uint32_t>(check_slots.size());
      map_.apply_iteration(plan[stage_start], lambda_kl);
      renderer.set_device_batch(recorder, pyramid, patch_draw(plan[stage_start], stage_start, phase), intrinsics);
      store.record_zero_gradients(recorder, kTrackingPose);
      map_.iteration().record(recorder, store.parameters(kTrackingPose), map_.occupancy(), field::ParameterGradients::skip,
                              store.gradients(kTrackingPose), slot);
      renderer.record_keep_lowest_loss(recorder, slot, store.parameters(kTrackingPose), 6, best_pose_, false);
      recorder.copy(kept_pose_offset(), store.parameters(kTrackingPose));
      check_slots.emplace_back(stage_start, slot);
      zero_gradients = true;
    }
  }
  recorder.end();
  gpu::SubmitInfo submit;
  if (prologue) submit.wait = prologue->wait;
  recorder.submit(submit);
  recorder.wait();
  map_.end_planned_phase();
  const std::vector<loss::LossValues> losses =
      renderer.read_losses_of_slots(n + static_cast<uint32_t>(check_slots.size()));
  for (const auto& [start, check] : check_slots) result.stage_checks.emplace_back(losses[start], losses[check]);
  if (n > 0) {
    result.losses.first = losses.front();
    result.losses.last = losses[n - 1];
    result.losses.iterations = n;
  }
  if (compare) result.same_rays.emplace(losses[finest_first], losses[n - 1]);
  std::vector<float> offset = store.download(kTrackingPose);
  if (keep_best) {
    const std::vector<float> kept = best_pose_.download<float>(0, 7);
    offset.assign(kept.begin() + 1, kept.end());
    result.kept_loss = kept[0];
  }
  result.pose = apply_offset(initial, {offset[0], offset[1], offset[2], offset[3], offset[4], offset[5]});
  result.correction = largest_coordinates(offset);
  return result;
}

}  // namespace slaim::slam
