#include "slaim/slam/tracker.hpp"

#include <algorithm>

namespace slaim::slam {

Tracker::Tracker(Map& map, const TrackingOptions& options) : map_(map), options_(options) {}

Tracker::Result Tracker::track(const std::vector<loss::ImageLevel>& pyramid, const Intrinsics& intrinsics,
                               const Eigen::Isometry3d& initial) {
  auto& store = map_.store();
  auto& adam = map_.adam();
  auto& renderer = map_.renderer();
  auto& recorder = map_.recorder();
  renderer.set_base_pose(0, initial);
  store.upload(kTrackingPose, std::vector<float>(6, 0.0f));
  adam.reset(kTrackingPose);
  const uint32_t top = map_.options().coarse_to_fine == CoarseToFine::none ? 0 : options_.pyramid_level;
  Result result;
  const uint32_t n = options_.iterations;
  // The first iteration of the finest schedule level, whose rays the last iteration reuses.
  uint32_t finest_first = n;
  for (uint32_t i = 0; i < n; ++i)
    if (Map::schedule_level(i, n, top) == 0) {
      finest_first = i;
      break;
    }
  const bool compare = finest_first + 1 < n;
  loss::PatchBatch finest_batch;
  // The whole phase is one recording: each iteration uploads its batch at its point of the
  // recording and sums its losses into its own slot, read once after the submission.
  recorder.begin();
  for (uint32_t i = 0; i < n; ++i) {
    const uint32_t schedule = Map::schedule_level(i, n, top);
    map_.apply_schedule_level(schedule);
    const uint32_t level = map_.loss_level(schedule);
    const uint32_t side = loss::receptive_field_side(level);
    const uint32_t patches = std::max(1u, options_.rays / (side * side));
    if (compare && i + 1 == n) {
      renderer.set_batch(recorder, finest_batch, intrinsics);
    } else {
      loss::PatchBatch batch = loss::sample_patches({&pyramid}, level, {patches}, map_.rng());
      renderer.set_batch(recorder, batch, intrinsics);
      if (compare && i == finest_first) finest_batch = std::move(batch);
    }
    store.record_zero_gradients(recorder, kTrackingPose);
    // The network stays fixed: no parameter gradients, no field step.
    map_.iteration().record(recorder, store.parameters(kTrackingPose), map_.occupancy(), field::ParameterGradients::skip,
                            store.gradients(kTrackingPose), i);
    adam.record_step(recorder, kTrackingPose);
  }
  recorder.submit_and_wait();
  const std::vector<loss::LossValues> losses = renderer.read_losses_of_slots(n);
  if (n > 0) {
    result.losses.first = losses.front();
    result.losses.last = losses.back();
    result.losses.iterations = n;
  }
  if (compare) result.same_rays.emplace(losses[finest_first], losses.back());
  map_.apply_schedule_level(0);
  const std::vector<float> offset = store.download(kTrackingPose);
  result.pose = apply_offset(initial, {offset[0], offset[1], offset[2], offset[3], offset[4], offset[5]});
  return result;
}

}  // namespace slaim::slam
