#pragma once
#include <CLI/CLI.hpp>
#include <string>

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

// Each subcommand registers itself on the app; the callback runs when it is chosen.
void add_devices_command(CLI::App& app, const GlobalOptions& global);
void add_bench_command(CLI::App& app, const GlobalOptions& global);
void add_eval_ate_command(CLI::App& app);
void add_synth_command(CLI::App& app);
void add_eval_mesh_command(CLI::App& app);
void add_run_command(CLI::App& app, const GlobalOptions& global);

// The `eval` group that several evaluations join; created by whichever registers first.
CLI::App* eval_command(CLI::App& app);

}  // namespace slaim::app
