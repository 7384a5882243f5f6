#include <chrono>
#include <cstdio>
#include <random>

#include "commands.hpp"
#include "slaim/field/adam.hpp"
#include "slaim/field/parameter_store.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/render/field_iteration.hpp"
#include "slaim/slam/map.hpp"

namespace slaim::app {

// Whole iterations as the tracker and mapper run them, on frame 0 of the synthetic room at
// 320x240 with the occupancy of its depth: rays, marching, field forward and backward,
// losses, pose gradients and Adam, one submission each.
std::string bench_render_json(gpu::Context& context, uint32_t repetitions) {
  io::SyntheticSceneOptions scene_options;
  scene_options.frames = 1;
  io::SyntheticScene scene(scene_options);
  Frame frame = scene.render(0);
  auto pyramid = loss::build_pyramid(frame, 2);

  render::SceneBox box;
  box.minimum = Eigen::Vector3d(-2.2, -1.7, -0.2);
  box.maximum = Eigen::Vector3d(2.2, 1.7, 2.8);
  render::RenderOptions render_options;
  loss::LossOptions loss_options;
  field::FieldConfig field_config;
  field_config.grid.finest_resolution = static_cast<uint32_t>(box.side() / 0.02);
  const uint32_t max_rays = 4096;

  field::ParameterStore store(context);
  field::NeuralField field(context, field_config, store);
  store.add_group(slam::kPoseOffsets, std::vector<float>(6, 0.0f));
  field::Adam adam(context, store);
  field::add_field_groups(adam, field::AdamSettings{}.learning_rate);
  adam.add_group(slam::kPoseOffsets, {1e-3f, 0.9f, 0.99f, 1e-15f, 0.0f, false});
  render::Renderer renderer(context, render_options, loss_options, box, max_rays, 1);
  renderer.set_base_pose(0, scene.pose(0));
  render::OccupancyGrid occupancy(context, render_options.grid_resolution);
  occupancy.mark_depth(frame, scene.pose(0), box, 3);
  occupancy.upload();
  render::FieldIteration iteration(renderer, field);
  gpu::Recorder recorder(context);
  std::mt19937 rng(3);
  field::ParameterGradients parameter_gradients = field::ParameterGradients::compute;
  auto run_iteration = [&] {  // one whole iteration on the batch set last; wall ms of its submission
    recorder.begin();
    store.record_zero_gradients(recorder);
    iteration.record(recorder, store.parameters(slam::kPoseOffsets), occupancy, parameter_gradients,
                     store.gradients(slam::kPoseOffsets));
    adam.record_step(recorder);
    auto start = std::chrono::steady_clock::now();
    recorder.submit_and_wait();
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  };

  struct Row {
    const char* name;
    uint32_t rays, level;
    bool mapping;
  };
  std::string rows;
  // Each repetition samples one batch and runs it twice: with overlapping patches sharing rays
  // (as the tracker and mapper run) and with the same patches duplicated (every patch-major
  // position its own ray), so both timings see the same patches.
  for (Row row : {Row{"tracking_gpl0", 2048, 0, false}, Row{"tracking_gpl2_level2", 2048, 2, false},
                  Row{"mapping", 4096, 0, true}, Row{"mapping_level2", 4096, 2, true}}) {
    parameter_gradients = row.mapping ? field::ParameterGradients::compute : field::ParameterGradients::skip;
    for (field::ParameterGroup g : field::kFieldGroups) adam.set_frozen(g, !row.mapping);
    uint32_t side = loss::receptive_field_side(row.level);
    std::vector<double> device_ms, host_ms, samples_per_ray, duplicated_ms, shared_fraction, unique_rays;
    for (uint32_t r = 0; r < repetitions + 1; ++r) {  // the first run warms up (pipeline compile)
      auto host_start = std::chrono::steady_clock::now();
      auto batch = loss::sample_patches({&pyramid}, row.level, {row.rays / (side * side)}, rng);
      renderer.set_batch(batch, frame.intrinsics);
      auto start = std::chrono::steady_clock::now();
      const double ms = run_iteration();
      if (r != 0) {
        device_ms.push_back(ms);
        host_ms.push_back(std::chrono::duration<double, std::milli>(start - host_start).count());
        uint32_t total = renderer.sample_count().buffer->download<uint32_t>(0, 1)[0];
        samples_per_ray.push_back(double(total) / batch.ray_count());
        shared_fraction.push_back(batch.shared_fraction());
        unique_rays.push_back(batch.ray_count());
      }
      renderer.set_batch(loss::expand_shared_rays(batch), frame.intrinsics);
      const double duplicated = run_iteration();
      if (r != 0) duplicated_ms.push_back(duplicated);
    }
    char text[768];
    std::snprintf(text, sizeof(text),
                  "%s    {\"iteration\": \"%s\", \"rays\": %u, \"pyramid_level\": %u, \"network_frozen\": %s, "
                  "\"ms\": %.2f, \"host_batch_ms\": %.2f, \"samples_per_ray\": %.1f, \"shared_fraction\": %.4f, "
                  "\"unique_rays\": %.0f, \"ms_without_sharing\": %.2f}",
                  rows.empty() ? "" : ",\n", row.name, (row.rays / (side * side)) * side * side, row.level,
                  row.mapping ? "false" : "true", median(device_ms), median(host_ms), median(samples_per_ray),
                  median(shared_fraction), median(unique_rays), median(duplicated_ms));
    rows += text;
  }
  char head[1024];
  std::snprintf(head, sizeof(head),
                "{\n  \"target\": \"render\",\n  \"device\": \"%s\",\n  \"driver\": \"%s %s\",\n"
                "  \"config\": {\"image\": \"synthetic room 320x240, frame 0\", \"max_samples_per_ray\": %u, "
                "\"depth_band_m\": %.2f, \"fine_step\": %.6f, \"fine_band_m\": %.2f, \"coarse_skip\": %s, \"grid_resolution\": %u, \"finest_resolution\": %u, \"repetitions\": %u, "
                "\"timing\": \"median wall time of submit_and_wait; host_batch_ms is patch sampling and upload; "
                "shared_fraction is 1 - unique rays / patch rays; ms_without_sharing runs the same patches duplicated\"},\n"
                "  \"peak_device_memory_mib\": %.1f,\n  \"results\": [\n",
                context.caps().device_name.c_str(), context.caps().driver_name.c_str(), context.caps().driver_info.c_str(),
                render_options.max_samples_per_ray, render_options.depth_band, render_options.fine_step,
                render_options.fine_band, render_options.coarse_skip ? "true" : "false", render_options.grid_resolution,
                field_config.grid.finest_resolution, repetitions, context.peak_allocated_bytes() / double(1 << 20));
  return std::string(head) + rows + "\n  ]\n}\n";
}

}  // namespace slaim::app
