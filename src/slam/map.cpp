#include "slaim/slam/map.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "slaim/gpu/limits.hpp"
#include "slaim/slam/schedule.hpp"

namespace slaim::slam {
namespace {
// Every group the optimisation changes.
std::array<field::ParameterGroup, 5> checked_groups() {
  return {field::kHashGrid, field::kGeometryMlp, field::kColourMlp, kPoseOffsets, kTrackingPose};
}
}  // namespace

render::SceneBox scene_box_from_depth(const Frame& frame, const Eigen::Isometry3d& pose, double margin) {
  const Intrinsics& k = frame.intrinsics;
  Eigen::AlignedBox3d box(pose.translation());
  for (uint32_t v = 0; v < k.height; v += 2)
    for (uint32_t u = 0; u < k.width; u += 2) {
      const float d = frame.depth[size_t(v) * k.width + u];
      if (!(d > 0)) continue;
      box.extend(pose * Eigen::Vector3d((u - k.cx) / k.fx * d, (v - k.cy) / k.fy * d, d));
    }
  render::SceneBox scene;
  scene.minimum = box.min() - Eigen::Vector3d::Constant(margin);
  scene.maximum = box.max() + Eigen::Vector3d::Constant(margin);
  return scene;
}

field::FieldConfig field_config_for_box(field::FieldConfig config, const render::SceneBox& box, double cell_size) {
  const double cells = std::ceil(box.side() / cell_size);
  config.grid.finest_resolution = std::max<uint32_t>(config.grid.base_resolution, static_cast<uint32_t>(cells));
  return config;
}

// The buffers the options size, checked against the device before the members allocate them.
const SlamOptions& checked_against_device(const gpu::Context& context, const SlamOptions& options,
                                          const render::SceneBox& box) {
  const field::FieldConfig field = field_config_for_box(options.field, box, options.scene.cell_size);
  const uint64_t table = field::hash_grid_parameter_count(field.grid);
  const uint64_t rays = options.max_rays();
  const uint64_t samples = rays * options.render.max_samples_per_ray;
  const uint64_t widest = std::max({uint64_t(field.grid.levels) * field.grid.features_per_level,
                                    uint64_t(field.geometry_hidden), uint64_t(field.colour_hidden)});
  const uint64_t cells = uint64_t(options.render.grid_resolution) * options.render.grid_resolution *
                         options.render.grid_resolution;
  const std::string samples_source = "render.max_samples_per_ray (" + std::to_string(options.render.max_samples_per_ray) +
                                     ") x rays (" + std::to_string(rays) + ", the most of tracking.rays, mapping.rays and their schedules' rays)";
  gpu::check_device_demands(
      context.caps(),
      {// Parameters, gradients and two Adam moments.
       {"the hash grid (field.log2_table_size " + std::to_string(field.grid.log2_table_size) + ", field.levels " +
            std::to_string(field.grid.levels) + ")",
        table * 4, table / std::max(1u, field.grid.features_per_level), 4},
       // Positions, colours and their gradients per sample, 16 bytes each; densities and weights 4.
       {"the renderer's samples, " + samples_source, samples * 16, 0, 5},
       // Features, hidden layers and their gradients per sample.
       {"the field's workspace for the samples, " + samples_source + " x the widest layer (" + std::to_string(widest) + ")",
        samples * widest * 4, samples * widest, 8},
       {"the occupancy grid (render.grid_resolution " + std::to_string(options.render.grid_resolution) + ")", cells * 4,
        0, 1}});
  return options;
}

uint32_t max_phase_iterations(const SlamOptions& options) {
  uint32_t tracking_slots = 0;
  for (const bool large_correction : {false, true}) {
    const std::vector<IterationPlan> tracking = plan_tracking(options.tracking, options, large_correction);
    uint32_t slots = static_cast<uint32_t>(tracking.size());
    if (options.tracking.revert_worse_stages)
      for (size_t i = 0; i < tracking.size(); ++i) slots += ends_coarse_stage(tracking, i) ? 1 : 0;
    tracking_slots = std::max(tracking_slots, slots);
  }
  return std::max({tracking_slots,
                   options.mapping.first_frame_iterations,
                   scheduled_iterations(options.mapping.local_iterations, options.mapping.local_schedule),
                   scheduled_iterations(options.mapping.global_iterations, options.mapping.global_schedule), 1u});
}

field::AdamSettings pose_adam_settings(double rotation_learning_rate, double translation_learning_rate) {
  field::AdamSettings settings;
  settings.learning_rate = static_cast<float>(rotation_learning_rate);
  settings.beta1 = 0.9f;
  settings.beta2 = 0.999f;
  settings.epsilon = 1e-12f;
  settings.l2 = 0.0f;
  settings.block = 6;
  settings.split = 3;
  settings.tail_learning_rate = static_cast<float>(translation_learning_rate);
  return settings;
}

Map::Map(gpu::Context& context, const SlamOptions& options, const render::SceneBox& box)
    : context_(context),
      options_(checked_against_device(context, options, box)),
      box_(box),
      max_slots_(options.mapping.max_keyframes + 1),
      store_(context),
      adam_(context, store_),
      field_(context, field_config_for_box(options.field, box, options.scene.cell_size), store_),
      renderer_(context, options.render, options.loss, box, options.max_rays(),
                max_slots_, max_phase_iterations(options), options.max_patch_positions()),
      iteration_(renderer_, field_),
      occupancy_(context, options.render.grid_resolution),
      recorder_(context),
      primitives_(context),
      rng_(static_cast<uint32_t>(options.seed)) {
  field::add_field_groups(adam_, options.mapping.network_learning_rate);
  store_.add_group(kPoseOffsets, std::vector<float>(6 * max_slots_, 0.0f));
  store_.add_group(kTrackingPose, std::vector<float>(6, 0.0f));
  adam_.add_group(kPoseOffsets,
                  pose_adam_settings(options.mapping.rotation_learning_rate, options.mapping.translation_learning_rate));
  adam_.add_group(kTrackingPose,
                  pose_adam_settings(options.tracking.rotation_learning_rate, options.tracking.translation_learning_rate));
  occupancy_.clear();
  size_t largest = 0;
  for (field::ParameterGroup group : checked_groups()) largest = std::max(largest, store_.count(group));
  parameter_sums_ = gpu::Buffer(context, std::size(checked_groups()) * gpu::kBindingAlignment, "parameter sums");
  parameter_sum_scratch_ =
      gpu::Buffer(context, gpu::Primitives::reduce_scratch_bytes(static_cast<uint32_t>(largest)), "parameter sum scratch");
}

void Map::record_parameter_check(gpu::Recorder& recorder) {
  const auto groups = checked_groups();
  for (size_t g = 0; g < std::size(groups); ++g)
    primitives_.reduce_sum(recorder, store_.parameters(groups[g]), static_cast<uint32_t>(store_.count(groups[g])),
                           parameter_sums_.range(g * gpu::kBindingAlignment, sizeof(float)), parameter_sum_scratch_);
}

bool Map::parameters_finite() const {
  const std::vector<float> sums = parameter_sums_.download<float>();
  for (size_t g = 0; g < std::size(checked_groups()); ++g)
    if (!std::isfinite(sums[g * gpu::kBindingAlignment / sizeof(float)])) return false;
  return true;
}

uint32_t Map::occupancy_dilation() const {
  const double cell = box_.side() / options_.render.grid_resolution;
  const double support = options_.loss.target == loss::TerminationTarget::None
                             ? 0.0
                             : loss::Sech2Target::kSupport * options_.loss.sigma;
  // With density updates the field decides which space around a surface stays occupied; the
  // forced cells then only keep the observed surface itself.
  if (density_driven_occupancy()) return options_.mapping.occupancy_dilation;
  return static_cast<uint32_t>(std::ceil(support / cell)) + options_.mapping.occupancy_dilation;
}

bool Map::density_driven_occupancy() const { return options_.render.occupancy_update_interval > 0; }

void Map::record_occupancy_update(gpu::Recorder& recorder) {
  occupancy_.record_update(recorder, renderer_.sample_positions(), renderer_.density(), renderer_.sample_dt(),
                           renderer_.sample_count(), options_.render.occupancy);
}

void Map::mark_observed(const Frame& frame, const Eigen::Isometry3d& pose) {
  occupancy_.mark_depth(frame, pose, box_, occupancy_dilation());
  if (!density_driven_occupancy()) {
    occupancy_.upload();
    return;
  }
  occupancy_.mark_frustum(frame.intrinsics, pose, box_, options_.render.z_near, options_.render.z_far);
  occupancy_.upload();
  recorder_.set_profile_section("occupancy refresh");
  recorder_.begin();
  occupancy_.record_refresh(recorder_, options_.render.occupancy);
  recorder_.submit_and_wait();
}

void Map::add_keyframe(const Frame& frame, const Eigen::Isometry3d& pose, std::unique_ptr<loss::DevicePyramid> pyramid) {
  if (keyframes_.size() + 1 >= max_slots_)
    throw std::runtime_error("more keyframes than mapping.max_keyframes (" + std::to_string(options_.mapping.max_keyframes) +
                             ") allows");
  keyframes_.push_back({frame.index, frame.timestamp, pose, std::move(pyramid)});
  mark_observed(frame, pose);
  const double budget = options_.mapping.keyframe_memory_mb * 1024.0 * 1024.0;
  // Beyond the budget the oldest keyframes (except the first, which anchors the map) leave the
  // optimisation; their poses stay as BA left them.
  const size_t window = options_.mapping.local_window;
  for (size_t i = 1; double(keyframe_bytes()) > budget && i + window < keyframes_.size(); ++i)
    if (keyframes_[i].optimised()) keyframes_[i].pyramid.reset();
}

size_t Map::keyframe_bytes() const {
  size_t bytes = 0;
  for (const auto& k : keyframes_)
    if (k.pyramid) bytes += k.pyramid->bytes();
  return bytes;
}

uint32_t Map::schedule_level(uint32_t i, uint32_t n, uint32_t top) {
  if (n == 0) return 0;
  const uint32_t done = static_cast<uint32_t>((uint64_t(i) * (top + 1)) / n);
  return top - std::min(done, top);
}

void Map::apply_iteration(const IterationPlan& step, double lambda_kl) {
  field_.set_max_active_level(step.active_grid_levels);
  renderer_.set_term_weights(static_cast<float>(step.colour_weight), static_cast<float>(step.depth_weight),
                             static_cast<float>(lambda_kl * step.kl_weight));
}

void Map::end_planned_phase() {
  field_.set_max_active_level(field_.config().grid.levels);
  renderer_.set_term_weights(1.0f, 1.0f, static_cast<float>(options_.loss.lambda_kl));
}

}  // namespace slaim::slam
