#pragma once
// Map checkpoints: everything needed to rebuild a slam::Map without the images it was made from.
//
//   DIR/map.yaml        format version, scene box, intrinsics, occupancy resolution, keyframe count
//   DIR/config.yaml     the resolved configuration (the SLAM options the map was built with)
//   DIR/parameters.bin  the parameter store: field weights, Adam moments, pose offsets (checksummed)
//   DIR/occupancy.bin   the occupancy grid's bits (checksummed)
//   DIR/keyframes.txt   per keyframe: frame index, timestamp, camera-to-world 3x4 (exact decimals)
//   DIR/trajectory.txt  every processed frame's pose (TUM format)
//
// Every file is written atomically; map.yaml is removed first and written last, so a folder with
// a map.yaml holds a complete set. Keyframe images are not stored: a restored map's keyframes have empty pyramids.
// Tracking against a restored map (localisation) needs no more: box, field and render settings,
// occupancy and parameters are all here.
#include <filesystem>
#include <memory>

#include "slaim/frame.hpp"
#include "slaim/io/config.hpp"
#include "slaim/io/trajectory.hpp"
#include "slaim/slam/map.hpp"

namespace slaim::slam {
class System;
}

namespace slaim::io {

// The version of map.yaml (and of the checkpoint's layout) this build writes and reads.
inline constexpr int kCheckpointFormatVersion = 1;

struct LoadedCheckpoint {
  std::unique_ptr<slam::Map> map;  // parameters, occupancy (uploaded) and keyframe poses restored
  Intrinsics intrinsics;           // the camera of the stream
  Trajectory trajectory;           // every processed frame's pose
  Config config;                   // the configuration the run used
};

// Writes the checkpoint of `system`'s map into `dir` (created if needed). `config` is the
// configuration the system's options were read from. Throws before the first frame (no map yet).
void save_checkpoint(const std::filesystem::path& dir, const slam::System& system, const Config& config);

// Rebuilds the map saved in `dir` on `context`. Throws std::runtime_error naming the file and
// what was expected: a missing file, another format version, a box or grid that disagrees with
// the configuration, parameters of another shape, damaged data.
LoadedCheckpoint load_checkpoint(gpu::Context& context, const std::filesystem::path& dir);

// The same, for tracking against the map with the settings of another run (localisation,
// slam::System::load_map): the map is built with slam::localisation_options(the checkpoint's
// options, `run`), so its renderer takes the run's tracking rays and loss settings. Throws
// std::runtime_error naming the checkpoint's config.yaml and the first key whose values in
// the checkpoint and in `run` differ in a way that changes rendering.
LoadedCheckpoint load_checkpoint(gpu::Context& context, const std::filesystem::path& dir, const slam::SlamOptions& run);

}  // namespace slaim::io
