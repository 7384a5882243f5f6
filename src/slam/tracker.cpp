#include "slaim/slam/tracker.hpp"

#include <algorithm>

#include "slaim/slam/schedule.hpp"

namespace slaim::slam {

Tracker::Tracker(Map& map, const TrackingOptions& options) : map_(map), options_(options) {}

Tracker::Result Tracker::track(const std::vector<loss::ImageLevel>& pyramid, const Intrinsics& intrinsics,
                               const Eigen::Isometry3d& initial) {
  auto& store = map_.store();
  auto& adam = map_.adam();
  auto& renderer = map_.renderer();
  auto& recorder = map_.recorder();
  const SlamOptions& options = map_.options();
  renderer.set_base_pose(0, initial);
  store.upload(kTrackingPose, std::vector<float>(6, 0.0f));
  adam.reset(kTrackingPose);
  const std::vector<IterationPlan> plan = plan_phase(
      {options_.iterations, options.coarse_to_fine == CoarseToFine::none ? 0 : options_.pyramid_level, 1},
      options_.schedule, options.coarse_to_fine, map_.field().config().grid.levels, options.max_grid_level_step,
      "tracking.schedule");
  Result result;
  const uint32_t n = static_cast<uint32_t>(plan.size());
  // The first iteration of the finest schedule level, whose rays the last iteration reuses.
  uint32_t finest_first = n;
  for (uint32_t i = 0; i < n; ++i)
    if (plan[i].stage == 0) {
      finest_first = i;
      break;
    }
  const bool compare = finest_first + 1 < n;
  const double lambda_kl = options_.lambda_kl.value_or(options.loss.lambda_kl);
  loss::PatchBatch finest_batch;
  bool zero_gradients = true;
  // The whole phase is one recording: each iteration uploads its batch at its point of the
  // recording and sums its losses into its own slot, read once after the submission.
  recorder.begin();
  for (uint32_t i = 0; i < n; ++i) {
    const IterationPlan& step = plan[i];
    map_.apply_iteration(step, lambda_kl);
    adam.set_learning_rates(kTrackingPose,
                            static_cast<float>(options_.rotation_learning_rate * step.rotation_learning_rate_scale),
                            static_cast<float>(options_.translation_learning_rate * step.translation_learning_rate_scale));
    const uint32_t side = loss::receptive_field_side(step.loss_level);
    const uint32_t patches = std::max(1u, options_.rays / (side * side));
    if (compare && i + 1 == n) {
      renderer.set_batch(recorder, finest_batch, intrinsics);
    } else {
      loss::PatchBatch batch = loss::sample_patches({&pyramid}, step.loss_level, {patches}, map_.rng(),
                                                    loss::RaySharing::Shared, options_.border_margin);
      renderer.set_batch(recorder, batch, intrinsics);
      if (compare && i == finest_first) finest_batch = std::move(batch);
    }
    if (zero_gradients) store.record_zero_gradients(recorder, kTrackingPose);
    // The network stays fixed: no parameter gradients, no field step.
    map_.iteration().record(recorder, store.parameters(kTrackingPose), map_.occupancy(), field::ParameterGradients::skip,
                            store.gradients(kTrackingPose), i);
    if (step.step_pose) adam.record_step(recorder, kTrackingPose);
    zero_gradients = step.step_pose;
  }
  recorder.submit_and_wait();
  map_.end_planned_phase();
  const std::vector<loss::LossValues> losses = renderer.read_losses_of_slots(n);
  if (n > 0) {
    result.losses.first = losses.front();
    result.losses.last = losses.back();
    result.losses.iterations = n;
  }
  if (compare) result.same_rays.emplace(losses[finest_first], losses.back());
  const std::vector<float> offset = store.download(kTrackingPose);
  result.pose = apply_offset(initial, {offset[0], offset[1], offset[2], offset[3], offset[4], offset[5]});
  return result;
}

}  // namespace slaim::slam
