#pragma once
#include <filesystem>

#include "slaim/io/config.hpp"
#include "slaim/io/dataset.hpp"
#include "slaim/io/slam_options.hpp"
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

}  // namespace slaim::slam::test
