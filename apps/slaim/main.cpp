#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <exception>
#include <iostream>

#include "commands.hpp"
#include "slaim/version.hpp"

namespace slaim::app {

CLI::Validator positive_number() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        double value = 0;
        try {
          size_t used = 0;
          value = std::stod(text, &used);
          if (used != text.size()) return "expected a positive number, got '" + text + "'";
        } catch (const std::exception&) {
          return "expected a positive number, got '" + text + "'";
        }
        return value > 0 && std::isfinite(value) ? "" : "expected a positive number, got '" + text + "'";
      },
      "POSITIVE");
}

}  // namespace slaim::app

int main(int argc, char** argv) {
  CLI::App app{"slaim: dense neural RGB-D SLAM (SLAIM) on Vulkan compute"};
  app.require_subcommand(0, 1);
  slaim::app::GlobalOptions global;
  app.set_version_flag("--version", std::string("slaim ") + slaim::kVersion);
  app.add_option("--device", global.device,
                 "Vulkan device: index or name substring (default: $SLAIM_DEVICE, else the first GPU)");
  app.add_flag("--validation", global.validation, "enable the Khronos validation layer");
  slaim::app::add_devices_command(app, global);
  slaim::app::add_bench_command(app, global);
  slaim::app::add_eval_ate_command(app);
  slaim::app::add_synth_command(app);
  slaim::app::add_eval_mesh_command(app);
  slaim::app::add_eval_basin_command(app, global);
  slaim::app::add_run_command(app, global);
  slaim::app::add_mesh_command(app, global);
  slaim::app::add_render_command(app, global);
  try {
    app.parse(argc, argv);
    if (app.get_subcommands().empty()) {
      std::cout << app.help();
      return 0;
    }
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const slaim::app::Interrupted& e) {
    std::fprintf(stderr, "slaim: %s\n", e.what());
    return 130;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "slaim: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
