#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "slaim/field/neural_field.hpp"
#include "slaim/gpu/recorder.hpp"

namespace slaim::app {
namespace {

// Points as the ray marcher produces them: rays of consecutive samples dt = sqrt(3)/1024
// apart, 32 per ray, starting at random points in random directions.
std::vector<float> ray_samples(uint32_t n, uint32_t samples_per_ray) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> uniform(0.2f, 0.8f);
  std::normal_distribution<float> normal;
  const float dt = std::sqrt(3.0f) / 1024.0f;
  std::vector<float> out;
  out.reserve(size_t(n) * 4);
  while (out.size() < size_t(n) * 4) {
    float o[3] = {uniform(rng), uniform(rng), uniform(rng)}, d[3] = {normal(rng), normal(rng), normal(rng)};
    float len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (uint32_t k = 0; k < samples_per_ray && out.size() < size_t(n) * 4; ++k)
      for (int c = 0; c < 4; ++c) out.push_back(c < 3 ? std::clamp(o[c] + d[c] / len * dt * k, 0.0f, 1.0f) : 1.0f);
  }
  return out;
}

std::string bench_field_json(gpu::Context& context, uint32_t repetitions) {
  field::FieldConfig config;
  std::string rows;
  for (uint32_t log2n : {16u, 18u}) {
    const uint32_t n = 1u << log2n;
    field::ParameterStore store(context);
    field::NeuralField nf(context, config, store);
    field::Adam adam(context, store);
    field::add_field_groups(adam, field::AdamSettings{}.learning_rate);
    auto workspace = nf.make_workspace(n);
    gpu::Buffer positions(context, size_t(n) * 16, "positions"), count(context, 256, "count");
    gpu::Buffer density(context, size_t(n) * 4, "density"), rgb(context, size_t(n) * 16, "rgb");
    gpu::Buffer grad_density(context, size_t(n) * 4, "grad density"), grad_rgb(context, size_t(n) * 16, "grad rgb");
    positions.upload(ray_samples(n, 32));
    count.upload(std::vector<uint32_t>{n});
    grad_density.upload(std::vector<float>(n, 1e-3f));
    grad_rgb.upload(std::vector<float>(size_t(n) * 4, 1e-3f));
    gpu::Recorder recorder(context);
    auto time = [&](auto&& record) {
      std::vector<double> ms;
      for (uint32_t r = 0; r < repetitions + 1; ++r) {  // the first run warms up (pipeline compile)
        recorder.begin();
        recorder.timestamp("begin");
        record();
        auto start = std::chrono::steady_clock::now();
        recorder.submit_and_wait();
        double elapsed = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
        if (r > 0) ms.push_back(elapsed);
      }
      // Kernels that label themselves with timestamps: the last run's breakdown, on stderr.
      const auto& marks = recorder.timestamps_ms();
      for (size_t i = 1; i < marks.size(); ++i)
        std::fprintf(stderr, "  %u samples: %-20s %8.2f ms\n", n, marks[i].first.c_str(), marks[i].second - marks[i - 1].second);
      if (marks.size() > 1) std::fprintf(stderr, "\n");
      return median(ms);
    };
    double forward = time([&] {
      nf.record_forward(recorder, workspace, positions, count, density, rgb, field::ParameterGradients::compute);
    });
    // Backward alone, after a forward recorded outside the timed submission.
    recorder.begin();
    nf.record_forward(recorder, workspace, positions, count, density, rgb, field::ParameterGradients::compute);
    recorder.submit_and_wait();
    double backward = time([&] {
      store.record_zero_gradients(recorder);
      nf.record_backward(recorder, workspace, positions, count, grad_density, grad_rgb,
                         field::ParameterGradients::compute, std::nullopt);
    });
    double step = time([&] {
      store.record_zero_gradients(recorder);
      recorder.timestamp("zero gradients");
      nf.record_forward(recorder, workspace, positions, count, density, rgb, field::ParameterGradients::compute);
      nf.record_backward(recorder, workspace, positions, count, grad_density, grad_rgb,
                         field::ParameterGradients::compute, std::nullopt);
      recorder.timestamp("backward end");
      adam.record_step(recorder);
      recorder.timestamp("adam");
    });
    char row[512];
    std::snprintf(row, sizeof(row),
                  "%s    {\"samples\": %u, \"forward_ms\": %.2f, \"backward_ms\": %.2f, \"step_ms\": %.2f, "
                  "\"forward_samples_per_s\": %.0f, \"backward_samples_per_s\": %.0f, \"step_samples_per_s\": %.0f}",
                  rows.empty() ? "" : ",\n", n, forward, backward, step, n / forward * 1e3, n / backward * 1e3,
                  n / step * 1e3);
    rows += row;
  }
  const auto& g = config.grid;
  char head[1024];
  std::snprintf(head, sizeof(head),
                "{\n  \"target\": \"field\",\n  \"device\": \"%s\",\n  \"driver\": \"%s %s\",\n"
                "  \"config\": {\"levels\": %u, \"features_per_level\": %u, \"log2_table_size\": %u, "
                "\"base_resolution\": %u, \"finest_resolution\": %u, \"geometry_hidden\": %u, \"geometry_outputs\": %u, "
                "\"color_hidden\": %u, \"points\": \"rays of 32 samples, dt = sqrt(3)/1024\", \"repetitions\": %u, "
                "\"timing\": \"median wall time of submit_and_wait\"},\n  \"results\": [\n",
                context.caps().device_name.c_str(), context.caps().driver_name.c_str(), context.caps().driver_info.c_str(),
                g.levels, g.features_per_level, g.log2_table_size, g.base_resolution, g.finest_resolution,
                config.geometry_hidden, config.geometry_outputs, config.colour_hidden, repetitions);
  return std::string(head) + rows + "\n  ]\n}\n";
}

}  // namespace

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

void add_bench_command(CLI::App& app, const GlobalOptions& global) {
  CLI::App* command = app.add_subcommand("bench", "measure a module's throughput and print JSON");
  static std::string target;
  static uint32_t repetitions = 5;
  static bool profile = false;
  static uint32_t fitted_iterations = 0;
  command->add_option("target", target, "what to measure: field, render")->required();
  command->add_option("--repetitions", repetitions, "timed runs after one warm-up")->check(positive_number());
  command->add_flag("--profile", profile, "render: per-kernel device times (GPU timestamps) for each iteration kind");
  command->add_option("--fitted-iterations", fitted_iterations,
                      "render: mapping iterations that fit the field to the frame before the timed rows, so that rays "
                      "turn opaque and stop early as on a map in use (0: the initial field, as the PyTorch peer runs)");
  command->callback([&global] {
    gpu::Context context(global.context_options());
    if (target == "field") {
      std::fputs(bench_field_json(context, repetitions).c_str(), stdout);
      return;
    }
    if (target == "render") {
      std::fputs(bench_render_json(context, repetitions, profile, fitted_iterations).c_str(), stdout);
      return;
    }
    throw std::invalid_argument("unknown bench target '" + target + "'; expected: field or render");
  });
}

}  // namespace slaim::app
