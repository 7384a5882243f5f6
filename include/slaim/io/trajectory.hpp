#pragma once
#include <Eigen/Geometry>
#include <filesystem>
#include <vector>

namespace slaim::io {

struct StampedPose {
  double timestamp = 0.0;
  Eigen::Isometry3d camera_to_world = Eigen::Isometry3d::Identity();
};
using Trajectory = std::vector<StampedPose>;

// TUM RGB-D format: "timestamp tx ty tz qx qy qz qw" per line, '#' comments.
Trajectory read_tum_trajectory(const std::filesystem::path& path);
// Written to a temporary file beside `path`, then renamed, so a crash never leaves half a file.
void write_tum_trajectory(const std::filesystem::path& path, const Trajectory& trajectory);

}  // namespace slaim::io
