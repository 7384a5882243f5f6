#pragma once
// Reading the SLAM option structs out of a configuration. Keys (all optional, defaults are the
// paper's): seed, coarse_to_fine (pyramid | max_grid | none), max_grid_level_step,
// scene.{box_min, box_max, margin, cell_size}, field.{levels, features_per_level,
// log2_table_size, base_resolution, geometry_hidden, color_hidden, seed},
// render.{step, max_samples_per_ray, grid_resolution, transmittance_floor, z_near, z_far},
// loss.{lambda_depth, lambda_kl, target (sech2 | gaussian | none), sharpness, sigma, log_epsilon},
// tracking.*, mapping.* (the fields of slam::TrackingOptions and slam::MappingOptions).
#include "slaim/io/config.hpp"
#include "slaim/slam/options.hpp"

namespace slaim::io {

void read_slam_options(ConfigReader& reader, slam::SlamOptions& options);

}  // namespace slaim::io
