#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>

#include "commands.hpp"
#include "slaim/field/adam.hpp"
#include "slaim/field/parameter_store.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/render/field_iteration.hpp"
#include "slaim/slam/map.hpp"
#include "slaim/slam/mapper.hpp"
#include "slaim/slam/tracker.hpp"

namespace slaim::app {

namespace {

// Per-kernel device times summed over several submissions.
struct KernelTotals {
  std::vector<gpu::Recorder::KernelTime> kernels;
  void add(const std::vector<gpu::Recorder::KernelTime>& profile) { gpu::Recorder::add_kernel_times(kernels, profile); }
  double ms(const std::string& kernel) const {
    for (const auto& k : kernels)
      if (k.kernel == kernel) return k.ms;
    return 0.0;
  }
};

std::string profile_json(KernelTotals totals, uint32_t submissions) {
  std::sort(totals.kernels.begin(), totals.kernels.end(), [](const auto& a, const auto& b) { return a.ms > b.ms; });
  std::string out = "[";
  for (const auto& k : totals.kernels) {
    char entry[256];
    std::snprintf(entry, sizeof(entry), "%s{\"kernel\": \"%s\", \"ms\": %.3f, \"dispatches\": %.1f}", out.size() > 1 ? ", " : "",
                  k.kernel.c_str(), k.ms / submissions, double(k.dispatches) / submissions);
    out += entry;
  }
  return out + "]";
}

void print_profile(const char* row, KernelTotals totals, uint32_t submissions) {
  std::sort(totals.kernels.begin(), totals.kernels.end(), [](const auto& a, const auto& b) { return a.ms > b.ms; });
  double sum = 0.0;
  for (const auto& k : totals.kernels) sum += k.ms;
  std::fprintf(stderr, "%s: %.2f ms of device time per iteration\n", row, sum / submissions);
  for (const auto& k : totals.kernels)
    std::fprintf(stderr, "  %-32s %9.3f ms %5.1f %%  x%.0f\n", k.kernel.c_str(), k.ms / submissions, 100.0 * k.ms / sum,
                 double(k.dispatches) / submissions);
}

// Queue submissions and host waits of one tracking phase and one mapping step (local and
// global BA) on frame 1 of the synthetic room at the paper's default settings, after a short
// initial mapping of frame 0: the work a real GPU would be left waiting on the host for.
std::string phase_counts_json(gpu::Context& context, const io::SyntheticScene& scene) {
  slam::SlamOptions options;
  options.mapping.first_frame_iterations = 2;  // only the counts are reported
  const uint32_t levels = std::max(options.tracking.pyramid_level, options.mapping.pyramid_level);
  Frame first = scene.render(0), second = scene.render(1);
  slam::Map map(context, options, slam::scene_box_from_depth(first, scene.pose(0), options.scene.margin));
  map.add_keyframe(first, scene.pose(0), loss::DevicePyramid::built(context, first, levels));
  slam::Mapper mapper(map, options.mapping);
  slam::Tracker tracker(map, options.tracking);
  mapper.initialise(first.intrinsics);
  gpu::Recorder& recorder = map.recorder();
  // immediate_transfers: synchronous uploads and downloads around the phase (each its own
  // submission and wait; none where the device memory is mapped, as on lavapipe).
  auto counts = [&](const char* phase, uint32_t iterations, auto&& run) {
    const uint64_t submissions = recorder.submissions(), waits = recorder.host_waits();
    const uint64_t immediate = context.immediate_submissions();
    run();
    char text[400];
    // upload_bytes: host data the phase's last submission copied in through staging (batches
    // drawn on the host); 0 for a phase that draws its batches on the device.
    std::snprintf(text, sizeof(text),
                  "{\"phase\": \"%s\", \"iterations\": %u, \"submissions\": %llu, \"host_waits\": %llu, "
                  "\"immediate_transfers\": %llu, \"upload_bytes_last_submission\": %llu}",
                  phase, iterations, static_cast<unsigned long long>(recorder.submissions() - submissions),
                  static_cast<unsigned long long>(recorder.host_waits() - waits),
                  static_cast<unsigned long long>(context.immediate_submissions() - immediate),
                  static_cast<unsigned long long>(recorder.staged_bytes()));
    return std::string(text);
  };
  // The frame's pyramid on the device, built before the phase as System builds it.
  loss::DevicePyramid device_pyramid(context, second.intrinsics.width, second.intrinsics.height, levels);
  recorder.begin();
  device_pyramid.record_build(recorder, second);
  recorder.submit_and_wait();
  Eigen::Isometry3d pose = scene.pose(0);
  std::string tracking = counts("tracking", options.tracking.iterations,
                                [&] { pose = tracker.track(device_pyramid, second.intrinsics, pose, 1).pose; });
  std::string mapping = counts("mapping step (local + global BA)",
                               options.mapping.local_iterations + options.mapping.global_iterations,
                               [&] { mapper.step(second.intrinsics, &device_pyramid, &pose); });
  return "[" + tracking + ", " + mapping + "]";
}

}  // namespace

// Whole iterations as the tracker and mapper run them, on frame 0 of the synthetic room at
// 320x240 with the occupancy of its depth: rays, marching, field forward and backward,
// losses, pose gradients and Adam, one submission each; then a view batch.
std::string bench_render_json(gpu::Context& context, uint32_t repetitions, bool profile, uint32_t fitted_iterations) {
  io::SyntheticSceneOptions scene_options;
  scene_options.frames = 2;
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
  // One whole iteration on `batch`: wall ms of its submission; the batch's upload is part of
  // the recording, as in the tracker and the mapper.
  auto run_iteration = [&](const loss::PatchBatch& batch) {
    recorder.begin();
    renderer.set_batch(recorder, batch, frame.intrinsics);
    store.record_zero_gradients(recorder);
    iteration.record(recorder, store.parameters(slam::kPoseOffsets), occupancy, parameter_gradients,
                     store.gradients(slam::kPoseOffsets));
    adam.record_step(recorder);
    auto start = std::chrono::steady_clock::now();
    recorder.submit_and_wait();
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  };

  // A field fitted to the frame, whose rays turn opaque and stop early as on a map in use: the
  // backward pass then skips the samples past each ray's stop (live_fraction below).
  // The camera stays where it is while the field fits.
  adam.set_frozen(slam::kPoseOffsets, true);
  for (uint32_t i = 0; i < fitted_iterations; ++i) run_iteration(loss::sample_patches({&pyramid}, 0, {max_rays}, rng));
  adam.set_frozen(slam::kPoseOffsets, false);
  // Every row starts from this field: the mapping rows train it, and a field trained further
  // stops more rays early, which would make a later row's backward pass cheaper than an
  // earlier one's.
  std::vector<std::vector<float>> field_at_start;
  for (field::ParameterGroup g : field::kFieldGroups) field_at_start.push_back(store.download(g));

  struct Row {
    const char* name;
    uint32_t rays, level;
    field::ParameterGradients trains;  // skip: tracking, the network fixed
  };
  std::string rows;
  // The warm-up of every row is profiled: a kernel's first dispatch there includes the
  // driver's pipeline compile where the driver compiles lazily (lavapipe does).
  std::vector<std::pair<std::string, double>> first_uses;  // kernel, first dispatch minus a later one
  // After a row's runs: its kernels' first uses (the warm-up minus a steady run; without
  // --profile one more run, untimed and profiled, is that reference) and, with --profile, its
  // table on stderr and the profile field of its JSON line (empty otherwise).
  auto finish_profile = [&](const char* name, const KernelTotals& warm_up, const KernelTotals& kernel_totals,
                            auto&& run_untimed) {
    KernelTotals steady = kernel_totals;
    uint32_t steady_runs = repetitions;
    if (!profile) {
      recorder.set_profiling(true);
      run_untimed();
      steady.add(recorder.kernel_profile());
      steady_runs = 1;
    }
    recorder.set_profiling(false);
    for (const auto& k : warm_up.kernels) {
      if (std::any_of(first_uses.begin(), first_uses.end(), [&](const auto& seen) { return seen.first == k.kernel; }))
        continue;
      first_uses.emplace_back(k.kernel, k.ms - steady.ms(k.kernel) / steady_runs);
    }
    if (!profile) return std::string();
    print_profile(name, kernel_totals, repetitions);
    return ", \"profile\": " + profile_json(kernel_totals, repetitions);
  };
  // Each repetition samples one batch and runs it twice: with overlapping patches sharing rays
  // (as the tracker and mapper run) and with the same patches duplicated (every patch-major
  // position its own ray), so both timings see the same patches.
  using field::ParameterGradients;
  for (Row row : {Row{"tracking_gpl0", 2048, 0, ParameterGradients::skip},
                  Row{"tracking_gpl2_level2", 2048, 2, ParameterGradients::skip},
                  Row{"mapping", 4096, 0, ParameterGradients::compute},
                  Row{"mapping_level2", 4096, 2, ParameterGradients::compute},
                  // Local BA with the decoders held fixed (mapping.local_freeze_decoders).
                  Row{"mapping_decoders_fixed", 4096, 0, ParameterGradients::hash_grid},
                  // The fixed cost of an iteration: what does not shrink with the rays.
                  Row{"tracking_64_rays", 64, 0, ParameterGradients::skip},
                  Row{"mapping_64_rays", 64, 0, ParameterGradients::compute}}) {
    parameter_gradients = row.trains;
    for (size_t g = 0; g < std::size(field::kFieldGroups); ++g) store.upload(field::kFieldGroups[g], field_at_start[g]);
    for (field::ParameterGroup g : field::kFieldGroups)
      adam.set_frozen(g, row.trains == ParameterGradients::skip ||
                             (row.trains == ParameterGradients::hash_grid && g.name() != field::kHashGrid.name()));
    uint32_t side = loss::receptive_field_side(row.level);
    std::vector<double> device_ms, host_ms, samples_per_ray, live_fraction, duplicated_ms, shared_fraction, unique_rays;
    KernelTotals kernel_totals, warm_up;
    loss::PatchBatch last_batch;
    for (uint32_t r = 0; r < repetitions + 1; ++r) {  // the first run warms up (pipeline compile)
      recorder.set_profiling(r == 0 || profile);
      auto host_start = std::chrono::steady_clock::now();
      auto batch = loss::sample_patches({&pyramid}, row.level, {row.rays / (side * side)}, rng);
      auto start = std::chrono::steady_clock::now();
      const double ms = run_iteration(batch);
      if (r == 0) warm_up.add(recorder.kernel_profile());
      if (r != 0 && profile) kernel_totals.add(recorder.kernel_profile());
      if (r != 0) {
        device_ms.push_back(ms);
        host_ms.push_back(std::chrono::duration<double, std::milli>(start - host_start).count());
        uint32_t total = renderer.sample_count().buffer->download<uint32_t>(0, 1)[0];
        samples_per_ray.push_back(double(total) / batch.ray_count());
        const uint32_t live = renderer.live_sample_count().buffer->download<uint32_t>(0, 1)[0];
        live_fraction.push_back(total > 0 ? double(live) / total : 0.0);
        shared_fraction.push_back(batch.shared_fraction());
        unique_rays.push_back(batch.ray_count());
      }
      last_batch = loss::expand_shared_rays(batch);
      const double duplicated = run_iteration(last_batch);
      if (r != 0) duplicated_ms.push_back(duplicated);
    }
    const std::string profile_field =
        finish_profile(row.name, warm_up, kernel_totals, [&] { run_iteration(last_batch); });
    std::vector<char> text(1024 + profile_field.size());
    std::snprintf(text.data(), text.size(),
                  "%s    {\"iteration\": \"%s\", \"rays\": %u, \"pyramid_level\": %u, \"network_frozen\": %s, \"trains\": \"%s\", "
                  "\"ms\": %.2f, \"host_batch_ms\": %.2f, \"samples_per_ray\": %.1f, \"live_fraction\": %.3f, "
                  "\"shared_fraction\": %.4f, "
                  "\"unique_rays\": %.0f, \"ms_without_sharing\": %.2f%s}",
                  rows.empty() ? "" : ",\n", row.name, (row.rays / (side * side)) * side * side, row.level,
                  row.trains == ParameterGradients::skip ? "true" : "false",
                  row.trains == ParameterGradients::skip        ? "nothing"
                  : row.trains == ParameterGradients::hash_grid ? "hash grid"
                                                                : "whole field",
                  median(device_ms), median(host_ms), median(samples_per_ray), median(live_fraction),
                  median(shared_fraction), median(unique_rays), median(duplicated_ms), profile_field.c_str());
    rows += text.data();
  }
  {
    // A view batch as slam::ViewRenderer records one (FieldIteration::record_view: the field's
    // colour and density with nothing kept, then compositing; no losses, no backward pass), on
    // the pixels and measured depths of a tracking batch, so that it marches as they do.
    for (size_t g = 0; g < std::size(field::kFieldGroups); ++g) store.upload(field::kFieldGroups[g], field_at_start[g]);
    render::FieldIteration view_iteration(renderer, field, field::NeuralField::WorkspaceUse::rendering);
    std::vector<double> device_ms, host_ms, samples_per_ray;
    KernelTotals kernel_totals, warm_up;
    auto run_view = [&](bool timed) {
      auto host_start = std::chrono::steady_clock::now();
      const loss::PatchBatch batch = loss::sample_patches({&pyramid}, 0, {max_rays}, rng);
      auto host_end = std::chrono::steady_clock::now();
      recorder.begin();
      renderer.set_batch(recorder, batch, frame.intrinsics);
      view_iteration.record_view(recorder, store.parameters(slam::kPoseOffsets), occupancy);
      auto start = std::chrono::steady_clock::now();
      recorder.submit_and_wait();
      if (!timed) return;
      device_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
      host_ms.push_back(std::chrono::duration<double, std::milli>(host_end - host_start).count());
      samples_per_ray.push_back(double(renderer.sample_count().buffer->download<uint32_t>(0, 1)[0]) / batch.ray_count());
    };
    for (uint32_t r = 0; r < repetitions + 1; ++r) {  // the first run warms up (pipeline compile)
      recorder.set_profiling(r == 0 || profile);
      run_view(r != 0);
      if (r == 0) warm_up.add(recorder.kernel_profile());
      if (r != 0 && profile) kernel_totals.add(recorder.kernel_profile());
    }
    const std::string profile_field = finish_profile("view", warm_up, kernel_totals, [&] { run_view(false); });
    std::vector<char> text(512 + profile_field.size());
    std::snprintf(text.data(), text.size(),
                  ",\n    {\"iteration\": \"view\", \"rays\": %u, \"pyramid_level\": 0, \"network_frozen\": true, "
                  "\"trains\": \"nothing\", \"ms\": %.2f, \"host_batch_ms\": %.2f, \"samples_per_ray\": %.1f%s}",
                  max_rays, median(device_ms), median(host_ms), median(samples_per_ray), profile_field.c_str());
    rows += text.data();
  }
  const std::string phases = phase_counts_json(context, scene);
  std::sort(first_uses.begin(), first_uses.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  std::string slowest_first_uses;
  for (size_t i = 0; i < std::min<size_t>(first_uses.size(), 5); ++i) {
    char entry[160];
    std::snprintf(entry, sizeof entry, "%s{\"kernel\": \"%s\", \"ms\": %.1f}", i ? ", " : "", first_uses[i].first.c_str(),
                  first_uses[i].second);
    slowest_first_uses += entry;
  }
  const auto slowest = first_uses.empty() ? std::pair<std::string, double>{"", 0.0} : first_uses.front();
  std::vector<char> head(2048 + phases.size() + slowest_first_uses.size());
  std::snprintf(head.data(), head.size(),
                "{\n  \"target\": \"render\",\n  \"device\": \"%s\",\n  \"driver\": \"%s %s\",\n"
                "  \"config\": {\"image\": \"synthetic room 320x240, frame 0\", \"max_samples_per_ray\": %u, "
                "\"depth_band_m\": %.2f, \"cone_angle\": %.4f, \"guided_samples\": %u, \"fine_band_m\": %.2f, \"coarse_skip\": %s, \"grid_resolution\": %u, \"finest_resolution\": %u, \"repetitions\": %u, \"fitted_iterations\": %u, "
                "\"timing\": \"median wall time of submit_and_wait; host_batch_ms is patch sampling (the batch upload is part of the submission); "
                "shared_fraction is 1 - unique rays / patch rays; ms_without_sharing runs the same patches duplicated; "
                "live_fraction is the share of samples before their ray's early stop, the ones the backward pass works on; every row starts from the same field (the initial one, or the fitted one)\"},\n"
                "  \"peak_device_memory_mib\": %.1f,\n"
                "  \"slowest_first_use\": {\"kernel\": \"%s\", \"ms\": %.1f, \"note\": \"first dispatch minus a later one: "
                "the pipeline compile where the driver compiles on first use; near 0 with a warm shader cache\"},\n"
                "  \"slowest_first_uses\": [%s],\n"
                "  \"phases\": %s,\n"
                "  \"results\": [\n",
                context.caps().device_name.c_str(), context.caps().driver_name.c_str(), context.caps().driver_info.c_str(),
                render_options.max_samples_per_ray, render_options.depth_band, render_options.cone_angle, render_options.guided_samples,
                render_options.fine_band, render_options.coarse_skip ? "true" : "false", render_options.grid_resolution,
                field_config.grid.finest_resolution, repetitions, fitted_iterations,
                context.peak_allocated_bytes() / double(1 << 20),
                slowest.first.c_str(), slowest.second, slowest_first_uses.c_str(), phases.c_str());
  return std::string(head.data()) + rows + "\n  ]\n}\n";
}

}  // namespace slaim::app
