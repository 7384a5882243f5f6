#include "slaim/io/slam_options.hpp"

#include <stdexcept>
#include <string>
#include <vector>

namespace slaim::io {

namespace {

void read_vector3(ConfigReader& reader, const std::string& key, std::optional<Eigen::Vector3d>& value) {
  std::vector<double> numbers;
  if (!reader.read(key, numbers, Range::any(), 3)) return;
  value = Eigen::Vector3d(numbers[0], numbers[1], numbers[2]);
}

void read_counts(ConfigReader& reader, const std::string& key, std::vector<uint32_t>& value, Range range) {
  std::vector<int32_t> numbers;
  if (!reader.read(key, numbers, range)) return;
  value.assign(numbers.begin(), numbers.end());
}

// Lists of one value per coarse-to-fine level, coarsest first (slam::LevelSchedule).
void read_schedule(ConfigReader& reader, const std::string& prefix, slam::LevelSchedule& s) {
  read_counts(reader, prefix + ".iterations", s.iterations, Range{0, 10000});
  reader.read(prefix + ".max_grid_fraction", s.max_grid_fraction, Range{0.0, 1.0, true, false});
  reader.read(prefix + ".rotation_learning_rate_scale", s.rotation_learning_rate_scale, Range::non_negative());
  reader.read(prefix + ".translation_learning_rate_scale", s.translation_learning_rate_scale, Range::non_negative());
  reader.read(prefix + ".colour_weight", s.colour_weight, Range::non_negative());
  reader.read(prefix + ".depth_weight", s.depth_weight, Range::non_negative());
  reader.read(prefix + ".kl_weight", s.kl_weight, Range::non_negative());
  read_counts(reader, prefix + ".pose_update_interval", s.pose_update_interval, Range{1, 10000});
  read_counts(reader, prefix + ".rays", s.rays, Range{1, 1 << 20});
}

void read_tracking(ConfigReader& reader, slam::TrackingOptions& t) {
  reader.read("tracking.iterations", t.iterations, Range{0, 10000});
  reader.read("tracking.rays", t.rays, Range{1, 1 << 20});
  reader.read("tracking.pyramid_level", t.pyramid_level, Range{0, 3});
  reader.read("tracking.rotation_learning_rate", t.rotation_learning_rate, Range::non_negative());
  reader.read("tracking.translation_learning_rate", t.translation_learning_rate, Range::non_negative());
  reader.read("tracking.constant_velocity", t.constant_velocity);
  reader.read("tracking.keep_best_pose", t.keep_best_pose);
  reader.read("tracking.revert_worse_stages", t.revert_worse_stages);
  reader.read("tracking.adam_epsilon", t.adam_epsilon, Range::non_negative());
  reader.read("tracking.reach_margin", t.reach_margin, Range::non_negative());
  reader.read("tracking.max_reach_boost", t.max_reach_boost, Range{1.0, 1000.0});
  reader.read("tracking.min_depth_fraction", t.min_depth_fraction, Range::unit_interval());
  reader.read("tracking.max_lost_frames", t.max_lost_frames, Range{0, 1000000});
  reader.read("tracking.lost_loss_rise", t.lost_loss_rise, Range::non_negative());
  read_schedule(reader, "tracking.schedule", t.schedule);
  reader.read("tracking.large_correction_translation", t.large_correction_translation, Range::non_negative());
  reader.read("tracking.large_correction_rotation_degrees", t.large_correction_rotation_degrees, Range{0.0, 180.0});
  reader.read("tracking.large_motion_translation", t.large_motion_translation, Range::non_negative());
  reader.read("tracking.large_motion_rotation_degrees", t.large_motion_rotation_degrees, Range{0.0, 180.0});
  read_schedule(reader, "tracking.large_correction_schedule", t.large_correction_schedule);
  reader.read("tracking.border_margin", t.border_margin, Range{0, 1000});
  reader.read("tracking.loss_tile", t.loss_tile, Range{1, 64});
  reader.read("tracking.lambda_kl", t.lambda_kl, Range::non_negative());
}

void read_mapping(ConfigReader& reader, slam::MappingOptions& m) {
  reader.read("mapping.keyframe_interval", m.keyframe_interval, Range{1, 100000});
  reader.read("mapping.interval", m.interval, Range{1, 100000});
  reader.read("mapping.max_unmapped_translation", m.max_unmapped_translation, Range::non_negative());
  reader.read("mapping.max_unmapped_rotation_degrees", m.max_unmapped_rotation_degrees, Range{0.0, 180.0});
  reader.read("mapping.first_frame_iterations", m.first_frame_iterations, Range{0, 100000});
  reader.read("mapping.local_iterations", m.local_iterations, Range{0, 10000});
  reader.read("mapping.global_iterations", m.global_iterations, Range{0, 10000});
  reader.read("mapping.final_global_steps", m.final_global_steps, Range{0, 100000});
  reader.read("mapping.local_window", m.local_window, Range{1, 1000});
  reader.read("mapping.rays", m.rays, Range{1, 1 << 20});
  reader.read("mapping.pyramid_level", m.pyramid_level, Range{0, 3});
  reader.read("mapping.loss_tile", m.loss_tile, Range{1, 64});
  reader.read("mapping.pose_update_interval", m.pose_update_interval, Range{1, 10000});
  reader.read("mapping.rotation_learning_rate", m.rotation_learning_rate, Range::non_negative());
  reader.read("mapping.translation_learning_rate", m.translation_learning_rate, Range::non_negative());
  reader.read("mapping.network_learning_rate", m.network_learning_rate, Range::positive());
  reader.read("mapping.max_keyframes", m.max_keyframes, Range{1, 100000});
  reader.read("mapping.keyframe_memory_mb", m.keyframe_memory_mb, Range::positive());
  reader.read("mapping.occupancy_dilation", m.occupancy_dilation, Range{0, 64});
  read_schedule(reader, "mapping.local_schedule", m.local_schedule);
  read_schedule(reader, "mapping.global_schedule", m.global_schedule);
  reader.read("mapping.local_freeze_decoders", m.local_freeze_decoders);
  reader.read("mapping.lambda_kl", m.lambda_kl, Range::non_negative());
  reader.read("mapping.asynchronous", m.asynchronous);
  reader.read("mapping.queue_length", m.queue_length, Range{1, 1000});
}

}  // namespace

void read_slam_options(ConfigReader& reader, slam::SlamOptions& o) {
  reader.read("seed", o.seed);
  reader.read_enum("coarse_to_fine", o.coarse_to_fine,
                   std::vector<std::pair<std::string, slam::CoarseToFine>>{{"pyramid", slam::CoarseToFine::pyramid},
                                                                           {"max_grid", slam::CoarseToFine::max_grid},
                                                                           {"none", slam::CoarseToFine::none}});
  reader.read("max_grid_level_step", o.max_grid_level_step, Range{1, 16});
  reader.read_enum("poses", o.poses,
                   std::vector<std::pair<std::string, slam::PoseSource>>{{"tracked", slam::PoseSource::tracked},
                                                                         {"ground_truth", slam::PoseSource::ground_truth}});
  reader.read("align_depth_to_colour_time", o.align_depth_to_colour_time);

  read_vector3(reader, "scene.box_min", o.scene.box_min);
  read_vector3(reader, "scene.box_max", o.scene.box_max);
  reader.read("scene.margin", o.scene.margin, Range::non_negative());
  reader.read("scene.max_box_side", o.scene.max_box_side, Range::positive());
  reader.read("scene.cell_size", o.scene.cell_size, Range::positive());

  auto& grid = o.field.grid;
  reader.read("field.levels", grid.levels, Range{1, 16});
  reader.read("field.features_per_level", grid.features_per_level, Range{2, 2});
  reader.read("field.log2_table_size", grid.log2_table_size, Range{8, 24});
  reader.read("field.base_resolution", grid.base_resolution, Range{2, 4096});
  reader.read("field.seed", grid.seed);
  reader.read("field.geometry_hidden", o.field.geometry_hidden, Range{1, 256});
  reader.read("field.color_hidden", o.field.colour_hidden, Range{1, 256});

  reader.read("render.step", o.render.step, Range::positive());
  reader.read("render.max_samples_per_ray", o.render.max_samples_per_ray, Range{1, 4096});
  reader.read("render.grid_resolution", o.render.grid_resolution, Range{8, 512});
  reader.read("render.transmittance_floor", o.render.transmittance_floor, Range{0.0, 1.0, false, true});
  reader.read("render.z_near", o.render.z_near, Range::non_negative());
  reader.read("render.z_far", o.render.z_far, Range::positive());
  reader.read("render.depth_band", o.render.depth_band, Range::non_negative());
  reader.read("render.depth_band_behind", o.render.depth_band_behind, Range::non_negative());
  reader.read("render.cone_angle", o.render.cone_angle, Range{0.0, 1.0});
  reader.read("render.guided_samples", o.render.guided_samples, Range{0, 4096});
  reader.read("render.fine_band", o.render.fine_band, Range::non_negative());
  reader.read("render.coarse_skip", o.render.coarse_skip);
  reader.read("render.occupancy_update_interval", o.render.occupancy_update_interval, Range{0, 100000});
  reader.read("render.occupancy_decay", o.render.occupancy.decay, Range{0.0, 1.0});
  reader.read("render.occupancy_threshold", o.render.occupancy.threshold_cap, Range::non_negative());
  reader.read("render.occupancy_seed", o.render.occupancy.seed, Range::non_negative());

  reader.read("loss.lambda_depth", o.loss.lambda_depth, Range::non_negative());
  reader.read_enum("loss.depth_reduce", o.loss.depth_reduce,
                   std::vector<std::pair<std::string, loss::DepthReduce>>{{"median", loss::DepthReduce::Median},
                                                                         {"gaussian", loss::DepthReduce::Gaussian}});
  reader.read("loss.lambda_kl", o.loss.lambda_kl, Range::non_negative());
  reader.read_enum("loss.target", o.loss.target,
                   std::vector<std::pair<std::string, loss::TerminationTarget>>{
                       {"sech2", loss::TerminationTarget::Sech2},
                       {"gaussian", loss::TerminationTarget::Gaussian},
                       {"none", loss::TerminationTarget::None}});
  reader.read("loss.sharpness", o.loss.sharpness, Range::positive());
  reader.read("loss.sigma", o.loss.sigma, Range::positive());
  reader.read("loss.log_epsilon", o.loss.log_epsilon, Range::positive());

  read_tracking(reader, o.tracking);
  read_mapping(reader, o.mapping);
  try {
    o.validate();
  } catch (const std::invalid_argument& e) {
    throw ConfigError(reader.config().name() + ": " + e.what());
  }
}

}  // namespace slaim::io
