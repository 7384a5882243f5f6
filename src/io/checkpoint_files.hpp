#pragma once
// The parsers of a checkpoint's files, apart from the map they fill, so that they can be
// tested and fuzzed without a device.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "slaim/frame.hpp"
#include "slaim/render/occupancy.hpp"
#include "slaim/slam/map.hpp"

namespace slaim::io::detail {

struct CheckpointMapFile {
  render::SceneBox box;
  Intrinsics intrinsics;
  uint32_t grid_resolution = 0;
  size_t keyframes = 0;
};
// map.yaml; throws std::runtime_error naming the file and the key that is missing or wrong.
CheckpointMapFile read_checkpoint_map(const std::filesystem::path& path);

// keyframes.txt; throws std::runtime_error naming the file and line of a bad entry.
std::vector<slam::Keyframe> read_checkpoint_keyframes(const std::filesystem::path& path);

struct OccupancyFile {
  std::vector<uint32_t> forced, seen;  // expected_words each
  std::vector<float> thickness;        // expected_cells
};
// occupancy.bin's bytes for a grid of `expected_resolution` (its word and cell counts);
// throws std::runtime_error naming `name` when the magic, version, sizes or checksum are wrong.
OccupancyFile parse_occupancy_file(const std::string& bytes, const std::string& name, uint32_t expected_resolution,
                                   size_t expected_words, size_t expected_cells);

}  // namespace slaim::io::detail
