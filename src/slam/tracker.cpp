#include "slaim/slam/tracker.hpp"

#include <algorithm>

namespace slaim::slam {

Tracker::Tracker(Map& map, const TrackingOptions& options)
    : map_(map), options_(options), adam_(options.rotation_learning_rate, options.translation_learning_rate) {}

Tracker::Result Tracker::track(const std::vector<loss::ImageLevel>& pyramid, const Intrinsics& intrinsics,
                               const Eigen::Isometry3d& initial) {
  auto& store = map_.store();
  auto& renderer = map_.renderer();
  auto& recorder = map_.recorder();
  map_.set_field_frozen(true);
  renderer.set_base_pose(0, initial);
  std::vector<float> offset(6, 0.0f);
  store.upload("tracking_pose", offset);
  adam_.reset(1);
  const uint32_t top = map_.options().coarse_to_fine == CoarseToFine::none ? 0 : options_.pyramid_level;
  Result result;
  for (uint32_t i = 0; i < options_.iterations; ++i) {
    const uint32_t schedule = Map::schedule_level(i, options_.iterations, top);
    map_.apply_schedule_level(schedule);
    const uint32_t level = map_.loss_level(schedule);
    const uint32_t side = loss::receptive_field_side(level);
    const uint32_t patches = std::max(1u, options_.rays / (side * side));
    renderer.set_batch(loss::sample_patches({&pyramid}, level, {patches}, map_.rng()), intrinsics);
    recorder.begin();
    store.record_zero_gradients(recorder, "tracking_pose");
    map_.iteration().record(recorder, store.parameters("tracking_pose"), map_.occupancy(), store.gradients("tracking_pose"));
    recorder.submit_and_wait();
    const loss::LossValues losses = renderer.read_losses();
    if (i == 0) result.losses.first = losses;
    result.losses.last = losses;
    ++result.losses.iterations;
    adam_.step(offset, store.download_gradients("tracking_pose"), {true});
    store.upload("tracking_pose", offset);
  }
  map_.apply_schedule_level(0);
  result.pose = apply_offset(initial, {offset[0], offset[1], offset[2], offset[3], offset[4], offset[5]});
  return result;
}

}  // namespace slaim::slam
