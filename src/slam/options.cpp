#include "slaim/slam/options.hpp"

#include <algorithm>
#include <sstream>
#include <stdexcept>
#include <string>

#include "slaim/slam/schedule.hpp"

namespace slaim::slam {

const char* to_string(CoarseToFine mode) {
  switch (mode) {
    case CoarseToFine::pyramid: return "pyramid";
    case CoarseToFine::max_grid: return "max_grid";
    case CoarseToFine::none: return "none";
  }
  return "?";
}

const char* to_string(PoseSource source) {
  switch (source) {
    case PoseSource::tracked: return "tracked";
    case PoseSource::ground_truth: return "ground_truth";
  }
  return "?";
}

void SlamOptions::validate() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
  if (scene.box_min.has_value() != scene.box_max.has_value())
    fail("scene.box_min and scene.box_max must be given together");
  if (scene.box_min && ((*scene.box_max - *scene.box_min).array() <= 0).any())
    fail("scene.box_max must exceed scene.box_min on every axis");
  if (render.z_far <= render.z_near) fail("render.z_far must exceed render.z_near");
  const auto side = [](uint32_t level) { return (4u << level) - 3u; };
  if (tracking.rays < side(tracking.pyramid_level) * side(tracking.pyramid_level))
    fail("tracking.rays (" + std::to_string(tracking.rays) + ") is smaller than one patch at tracking.pyramid_level");
  if (mapping.rays < side(mapping.pyramid_level) * side(mapping.pyramid_level))
    fail("mapping.rays (" + std::to_string(mapping.rays) + ") is smaller than one patch at mapping.pyramid_level");
  if (render.guided_samples > render.max_samples_per_ray)
    fail("render.guided_samples (" + std::to_string(render.guided_samples) + ") exceeds render.max_samples_per_ray (" +
         std::to_string(render.max_samples_per_ray) + ")");
  if (mapping.max_keyframes < 2) fail("mapping.max_keyframes must be at least 2");
  if (mapping.final_global_steps > 0 && scheduled_iterations(mapping.global_iterations, mapping.global_schedule) == 0)
    fail("mapping.final_global_steps (" + std::to_string(mapping.final_global_steps) +
         ") needs global BA iterations: mapping.global_iterations (or mapping.global_schedule.iterations) gives none");
  // The frames' pyramids are built to the phase's pyramid_level; a schedule may use fewer levels.
  auto check_schedule = [&](const LevelSchedule& schedule, const std::string& key, uint32_t pyramid_level,
                            const char* level_key) {
    const uint32_t levels = schedule_levels(schedule, key);
    if (levels > pyramid_level + 1)
      fail(key + " lists " + std::to_string(levels) + " levels, more than " + level_key + " (" +
           std::to_string(pyramid_level) + ") + 1");
    // In pyramid mode stage s compares at level s, the largest patch the stage can need.
    for (uint32_t i = 0; i < schedule.rays.size(); ++i) {
      const uint32_t stage = levels - 1 - i;
      if (schedule.rays[i] < side(stage) * side(stage))
        fail(key + ".rays: " + std::to_string(schedule.rays[i]) + " rays at level " + std::to_string(stage) +
             " are fewer than one patch there (" + std::to_string(side(stage) * side(stage)) + ")");
    }
  };
  for (const auto& [schedule, key] : tracking.schedules())
    check_schedule(*schedule, key, tracking.pyramid_level, "tracking.pyramid_level");
  check_schedule(mapping.local_schedule, "mapping.local_schedule", mapping.pyramid_level, "mapping.pyramid_level");
  check_schedule(mapping.global_schedule, "mapping.global_schedule", mapping.pyramid_level, "mapping.pyramid_level");
  // A tile's rays must fit every coarse level's budget.
  auto check_tiles = [&](uint32_t tile, const char* tile_key, uint32_t phase_rays, const LevelSchedule& schedule,
                         uint32_t pyramid_level) {
    if (tile == 0) fail(std::string(tile_key) + " must be at least 1");
    // Checked after the schedules, which then list at most pyramid_level + 1 levels.
    for (uint32_t level = 1; tile > 1 && level <= pyramid_level; ++level) {
      const uint32_t rays = schedule.rays.empty() || schedule.rays.size() <= level
                                ? phase_rays
                                : schedule.rays[schedule.rays.size() - 1 - level];
      const uint32_t needed = loss::tile_layout(level, tile).rays_per_tile();
      if (rays < needed)
        fail(std::string(tile_key) + " (" + std::to_string(tile) + ") needs " + std::to_string(needed) +
             " rays for one tile at pyramid level " + std::to_string(level) + ", where an iteration has " +
             std::to_string(rays));
    }
  };
  for (const auto& [schedule, key] : tracking.schedules())
    check_tiles(tracking.loss_tile, "tracking.loss_tile", tracking.rays, *schedule, tracking.pyramid_level);
  check_tiles(mapping.loss_tile, "mapping.loss_tile", mapping.rays, mapping.local_schedule, mapping.pyramid_level);
  check_tiles(mapping.loss_tile, "mapping.loss_tile", mapping.rays, mapping.global_schedule, mapping.pyramid_level);
  if (tracking.lambda_kl && !(*tracking.lambda_kl >= 0)) fail("tracking.lambda_kl must not be negative");
  if (mapping.lambda_kl && !(*mapping.lambda_kl >= 0)) fail("mapping.lambda_kl must not be negative");
  field::validate(field);
}

uint32_t most_rays(uint32_t phase_rays, const LevelSchedule& schedule) {
  uint32_t most = phase_rays;
  for (uint32_t r : schedule.rays) most = std::max(most, r);
  return most;
}

std::vector<std::pair<const LevelSchedule*, const char*>> TrackingOptions::schedules() const {
  std::vector<std::pair<const LevelSchedule*, const char*>> all{{&schedule, "tracking.schedule"}};
  if (large_correction_on()) all.emplace_back(&large_correction_schedule, "tracking.large_correction_schedule");
  return all;
}

uint32_t most_tracking_rays(const TrackingOptions& tracking) {
  uint32_t most = 0;
  for (const auto& [schedule, key] : tracking.schedules()) most = std::max(most, most_rays(tracking.rays, *schedule));
  return most;
}

uint32_t SlamOptions::max_rays() const {
  return std::max({most_tracking_rays(tracking), most_rays(mapping.rays, mapping.local_schedule),
                   most_rays(mapping.rays, mapping.global_schedule)});
}

uint32_t SlamOptions::max_patch_positions() const {
  uint32_t most = max_rays();
  auto phase = [&](uint32_t tile, uint32_t phase_rays, const LevelSchedule& schedule, uint32_t pyramid_level) {
    const uint32_t rays = most_rays(phase_rays, schedule);
    // A schedule lists at most pyramid_level + 1 levels (validate()).
    for (uint32_t level = 0; level <= pyramid_level; ++level) {
      const loss::TileLayout layout = loss::tile_layout(level, level > 0 ? tile : 1);
      most = std::max<uint32_t>(most, layout.tiles_for(rays) * layout.positions_per_tile());
    }
  };
  for (const auto& [schedule, key] : tracking.schedules())
    phase(tracking.loss_tile, tracking.rays, *schedule, tracking.pyramid_level);
  phase(mapping.loss_tile, mapping.rays, mapping.local_schedule, mapping.pyramid_level);
  phase(mapping.loss_tile, mapping.rays, mapping.global_schedule, mapping.pyramid_level);
  return most;
}

SlamOptions localisation_options(const SlamOptions& map, const SlamOptions& run) {
  auto differ = [](const std::string& key, const auto& in_map, const auto& in_run) {
    std::ostringstream message;
    message << std::boolalpha << key << " is " << in_map << " in the map's settings and " << in_run
            << " in the run's: a map is tracked against as it was built, so this setting must match (or be left out)";
    throw std::invalid_argument(message.str());
  };
  auto same = [&](const std::string& key, const auto& in_map, const auto& in_run) {
    if (!(in_map == in_run)) differ(key, in_map, in_run);
  };
  same("coarse_to_fine", std::string(to_string(map.coarse_to_fine)), std::string(to_string(run.coarse_to_fine)));
  if (map.coarse_to_fine == CoarseToFine::max_grid) same("max_grid_level_step", map.max_grid_level_step, run.max_grid_level_step);
  same("scene.cell_size", map.scene.cell_size, run.scene.cell_size);
  auto text = [](const Eigen::Vector3d& v) {
    std::ostringstream out;
    out << '[' << v.x() << ", " << v.y() << ", " << v.z() << ']';
    return out.str();
  };
  // A box the map took from its first frame's depth is not in its settings; the checkpoint holds it.
  if (map.scene.box_min && run.scene.box_min) {
    // Boxes that went through YAML text may differ in the last digit.
    auto close = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return (a - b).cwiseAbs().maxCoeff() <= 1e-9; };
    if (!close(*map.scene.box_min, *run.scene.box_min)) differ("scene.box_min", text(*map.scene.box_min), text(*run.scene.box_min));
    if (!close(*map.scene.box_max, *run.scene.box_max)) differ("scene.box_max", text(*map.scene.box_max), text(*run.scene.box_max));
  }
  const field::HashGridConfig &a = map.field.grid, &b = run.field.grid;
  same("field.levels", a.levels, b.levels);
  same("field.features_per_level", a.features_per_level, b.features_per_level);
  same("field.log2_table_size", a.log2_table_size, b.log2_table_size);
  same("field.base_resolution", a.base_resolution, b.base_resolution);
  same("field.geometry_hidden", map.field.geometry_hidden, run.field.geometry_hidden);
  same("field.color_hidden", map.field.colour_hidden, run.field.colour_hidden);
  const render::RenderOptions &r = map.render, &s = run.render;
  same("render.step", r.step, s.step);
  same("render.max_samples_per_ray", r.max_samples_per_ray, s.max_samples_per_ray);
  same("render.grid_resolution", r.grid_resolution, s.grid_resolution);
  same("render.transmittance_floor", r.transmittance_floor, s.transmittance_floor);
  same("render.z_near", r.z_near, s.z_near);
  same("render.z_far", r.z_far, s.z_far);
  same("render.depth_band", r.depth_band, s.depth_band);
  same("render.depth_band_behind", r.depth_band_behind, s.depth_band_behind);
  same("render.cone_angle", r.cone_angle, s.cone_angle);
  same("render.guided_samples", r.guided_samples, s.guided_samples);
  same("render.fine_band", r.fine_band, s.fine_band);
  same("render.coarse_skip", r.coarse_skip, s.coarse_skip);
  // Whether the marcher's cells come from densities, and at which threshold (decay and seed
  // only shape updates, and a frozen map has none).
  same("render.occupancy_update_interval", r.occupancy_update_interval, s.occupancy_update_interval);
  same("render.occupancy_threshold", r.occupancy.threshold_cap, s.occupancy.threshold_cap);
  SlamOptions merged = map;
  merged.seed = run.seed;
  merged.tracking = run.tracking;
  merged.loss = run.loss;
  merged.validate();
  return merged;
}

SlamOptions paper_default_options() {
  SlamOptions options;
  options.tracking.iterations = 12;
  options.tracking.rays = 1024;
  options.mapping.rays = 2048;
  options.mapping.local_iterations = 15;
  options.mapping.global_iterations = 15;
  return options;
}

}  // namespace slaim::slam
