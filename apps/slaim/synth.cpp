#include <chrono>
#include <cstdio>

#include "commands.hpp"
#include "slaim/io/synthetic.hpp"

namespace slaim::app {

void add_synth_command(CLI::App& app) {
  CLI::App* command = app.add_subcommand("synth", "render the built-in synthetic room into a TUM-format RGB-D sequence");
  auto options = std::make_shared<io::SyntheticSceneOptions>();
  auto out = std::make_shared<std::string>();
  command->add_option("--out", *out, "output folder (created if missing)")->required();
  command->add_option("--width", options->width, "image width in pixels")->capture_default_str();
  command->add_option("--height", options->height, "image height in pixels")->capture_default_str();
  command->add_option("--frames", options->frames, "number of frames")->capture_default_str();
  command->add_option("--noise", options->depth_noise,
                      "depth noise std. dev. in metres at 1 m, growing with depth squared (0 = none)")
      ->capture_default_str();
  command->add_option("--holes", options->hole_fraction, "share of depth pixels missing, in blobs (0 = none)")
      ->capture_default_str();
  command->add_option("--seed", options->seed, "seed of textures, trajectory wobble, noise and holes")->capture_default_str();
  command->add_option("--orbit-speed", options->orbit_speed, "degrees per second the camera travels around the room")
      ->capture_default_str();
  command->add_option("--wobble", options->wobble, "metres of hand-held shake")->capture_default_str();
  command->callback([options, out] {
    const auto start = std::chrono::steady_clock::now();
    io::generate_synthetic_scene(*options, *out);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("wrote %u frames of %ux%u to %s in %.2f s (rgb/, depth/, rgb.txt, depth.txt, groundtruth.txt, mesh.ply, camera.yaml)\n",
                options->frames, options->width, options->height, out->c_str(), seconds);
  });
}

}  // namespace slaim::app
