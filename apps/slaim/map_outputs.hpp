#pragma once
// Outputs that `slaim run` and `slaim mesh` both derive from a map.
#include <vector>

#include "progress.hpp"
#include "slaim/eval/mesh.hpp"
#include "slaim/io/trajectory.hpp"
#include "slaim/slam/map.hpp"
#include "slaim/slam/system.hpp"

namespace slaim::app {

// Marching cubes of the field's density over the map's box at `voxel_size` metres, culled to
// the keyframes' frusta (and, for keyframes that still hold their images, to what their depth
// saw), coloured by the colour decoder. `intrinsics` is the keyframes' camera. Each stage shows
// on `progress` (the density samples, the slowest, as a percentage) and the line is ended.
Mesh extract_mesh(slam::Map& map, const Intrinsics& intrinsics, double voxel_size, ProgressLine& progress);

io::Trajectory to_trajectory(const std::vector<slam::TrajectoryPose>& poses);
// Indices (into `poses`) of the keyframes, for marking them in plots.
std::vector<size_t> keyframe_indices(const std::vector<slam::TrajectoryPose>& poses);

}  // namespace slaim::app
