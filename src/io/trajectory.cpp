#include "slaim/io/trajectory.hpp"

#include <cstdio>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

namespace slaim::io {

void for_each_data_line(const std::filesystem::path& path,
                        const std::function<void(std::istringstream& fields, size_t line_number)>& parse) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": file does not exist or cannot be opened");
  std::string line;
  size_t line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream fields(line);
    parse(fields, line_number);
  }
}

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

std::string read_file(const std::filesystem::path& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open " + what);
  std::ostringstream contents;
  contents << in.rdbuf();
  if (in.bad()) throw std::runtime_error(path.string() + ": read failed");
  return contents.str();
}

void write_file_atomically(const std::filesystem::path& path, const std::string& contents) {
  std::filesystem::path temporary = path;
  temporary += ".tmp";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(temporary.string() + ": cannot open for writing");
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    if (!out) throw std::runtime_error(temporary.string() + ": write failed (disk full?)");
  }
  std::filesystem::rename(temporary, path);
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
