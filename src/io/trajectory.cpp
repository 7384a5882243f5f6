#include "slaim/io/trajectory.hpp"

#include "slaim/io/file.hpp"

#include <cstdio>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

namespace slaim::io {

Trajectory read_tum_trajectory(const std::filesystem::path& path) {
  Trajectory trajectory;
  for_each_data_line(path, [&](std::istringstream& fields, size_t line_number) {
    double t, tx, ty, tz, qx, qy, qz, qw;
    if (!(fields >> t >> tx >> ty >> tz >> qx >> qy >> qz >> qw))
      throw std::runtime_error(path.string() + ":" + std::to_string(line_number) +
                               ": expected 'timestamp tx ty tz qx qy qz qw'");
    Eigen::Quaterniond q(qw, qx, qy, qz);
    if (std::abs(q.norm() - 1.0) > 1e-3)
      throw std::runtime_error(path.string() + ":" + std::to_string(line_number) + ": quaternion is not unit length");
    StampedPose pose;
    pose.timestamp = t;
    pose.camera_to_world.linear() = q.normalized().toRotationMatrix();
    pose.camera_to_world.translation() = Eigen::Vector3d(tx, ty, tz);
    trajectory.push_back(pose);
  });
  return trajectory;
}

void write_tum_trajectory(const std::filesystem::path& path, const Trajectory& trajectory) {
  std::ostringstream out;
  out << "# timestamp tx ty tz qx qy qz qw\n" << std::fixed;
  for (const StampedPose& pose : trajectory) {
    Eigen::Quaterniond q(pose.camera_to_world.rotation());
    const Eigen::Vector3d& t = pose.camera_to_world.translation();
    out << std::setprecision(6) << pose.timestamp << std::setprecision(9) << ' ' << t.x() << ' ' << t.y() << ' '
        << t.z() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z() << ' ' << q.w() << '\n';
  }
  write_file_atomically(path, out.str());
}

}  // namespace slaim::io
