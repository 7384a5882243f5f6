#pragma once
#include <Eigen/Geometry>
#include <filesystem>
#include <functional>
#include <sstream>
#include <vector>

namespace slaim::io {

struct StampedPose {
  double timestamp = 0.0;
  Eigen::Isometry3d camera_to_world = Eigen::Isometry3d::Identity();
};
using Trajectory = std::vector<StampedPose>;

// Calls `parse` for each data line of a TUM-style text file (blank lines and '#' comments
// skipped) with its fields and 1-based line number; throws naming the file if it cannot open.
void for_each_data_line(const std::filesystem::path& path,
                        const std::function<void(std::istringstream& fields, size_t line_number)>& parse);

// TUM RGB-D format: "timestamp tx ty tz qx qy qz qw" per line, '#' comments.
Trajectory read_tum_trajectory(const std::filesystem::path& path);
// Written to a temporary file beside `path`, then renamed, so a crash never leaves half a file.
void write_tum_trajectory(const std::filesystem::path& path, const Trajectory& trajectory);

// The whole file as bytes; throws std::runtime_error "<path>: cannot open <what>" when it
// cannot be opened and "<path>: read failed" when reading fails.
std::string read_file(const std::filesystem::path& path, const std::string& what);

// Writes `contents` to `path` atomically (temporary file in the same folder, then rename).
void write_file_atomically(const std::filesystem::path& path, const std::string& contents);

}  // namespace slaim::io
