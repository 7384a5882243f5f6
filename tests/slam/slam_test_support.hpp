#pragma once
#include <filesystem>

#include "slaim/io/config.hpp"
#include "slaim/io/dataset.hpp"
#include "slaim/io/slam_options.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/io/trajectory.hpp"
#include "slaim/slam/system.hpp"
#include "support/source_tree.hpp"

namespace slaim::slam::test {

inline std::filesystem::path configs_folder() { return slaim::test::source_tree() / "configs"; }

// Reads every section a run reads, so unknown keys are caught as `slaim run` would.
// Configs meant to be inherited from name no dataset path; a placeholder stands in.
inline SlamOptions read_options(io::Config config, io::DatasetOptions* dataset = nullptr) {
  if (!config.has("dataset.path")) config.set("dataset.path", ".", "test");
  io::ConfigReader reader(config);
  io::DatasetOptions d;
  d.read(reader);
  if (dataset) *dataset = d;
  SlamOptions options;
  io::read_slam_options(reader, options);
  reader.accept_subtree("synthetic");
  reader.accept_subtree("output");
  reader.reject_unknown_keys();
  return options;
}

// The synthetic room rendered at width x height.
inline io::SyntheticScene synthetic_room(uint32_t width, uint32_t height, uint32_t frames) {
  io::SyntheticSceneOptions options;
  options.width = width;
  options.height = height;
  options.frames = frames;
  return io::SyntheticScene(options);
}

// Tiny settings for the tests that check the machinery, not the accuracy: the room's box at
// 5 cm cells, few rays, no pyramid, a keyframe every second frame, two BA iterations each.
inline SlamOptions tiny_options() {
  SlamOptions options;
  options.scene.box_min = Eigen::Vector3d(-2.1, -1.6, -0.1);
  options.scene.box_max = Eigen::Vector3d(2.1, 1.6, 2.7);
  options.scene.cell_size = 0.05;
  options.field.grid.log2_table_size = 12;
  options.render.grid_resolution = 32;
  options.tracking.iterations = 4;
  options.tracking.rays = 128;
  options.tracking.pyramid_level = 0;
  options.mapping.rays = 256;
  options.mapping.pyramid_level = 0;
  options.mapping.keyframe_interval = 2;
  options.mapping.first_frame_iterations = 20;
  options.mapping.local_iterations = 2;
  options.mapping.global_iterations = 2;
  return options;
}

// The system's trajectory as the ATE takes it.
inline io::Trajectory estimate_of(const System& system) {
  io::Trajectory trajectory;
  for (const auto& p : system.trajectory()) trajectory.push_back({p.timestamp, p.pose});
  return trajectory;
}

}  // namespace slaim::slam::test
