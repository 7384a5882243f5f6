#pragma once
#include <CLI/CLI.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "slaim/gpu/context.hpp"

namespace slaim::app {

// Options every subcommand shares.
struct GlobalOptions {
  std::string device;
  bool validation = false;
  gpu::ContextOptions context_options() const {
    gpu::ContextOptions options;
    options.device = device;
    options.validation = validation;
    return options;
  }
};

// CLI11's PositiveNumber names its range as 0 to DBL_MAX in 309 digits; this one says what it wants.
CLI::Validator positive_number();

// A command stopped by Ctrl-C after writing what it had; the process exits with 130.
struct Interrupted : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Each subcommand registers itself on the app; the callback runs when it is chosen.
void add_devices_command(CLI::App& app, const GlobalOptions& global);
void add_bench_command(CLI::App& app, const GlobalOptions& global);
void add_eval_ate_command(CLI::App& app);
void add_synth_command(CLI::App& app);
void add_eval_mesh_command(CLI::App& app);
void add_eval_basin_command(CLI::App& app, const GlobalOptions& global);
void add_run_command(CLI::App& app, const GlobalOptions& global);
void add_mesh_command(CLI::App& app, const GlobalOptions& global);
void add_render_command(CLI::App& app, const GlobalOptions& global);

// Median of timings; the benchmarks' statistic.
double median(std::vector<double> values);
// `slaim bench render`: JSON of tracking and mapping iterations on the synthetic room.
// With `profile`, every timed iteration carries a timestamp per command and each row lists its
// kernels' summed device time per iteration. `fitted_iterations` mapping iterations fit the
// field to the frame first (untimed).
std::string bench_render_json(gpu::Context& context, uint32_t repetitions, bool profile, uint32_t fitted_iterations = 0);

// The `eval` group that several evaluations join; created by whichever registers first.
CLI::App* eval_command(CLI::App& app);

}  // namespace slaim::app
