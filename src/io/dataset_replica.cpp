// Replica as NICE-SLAM ships it: <scene>/results/frame%06d.jpg and depth%06d.png (value /
// 6553.5), <scene>/traj.txt with one row-major 4x4 camera-to-world matrix per line, and
// cam_params.json beside the scenes (or the NICE-SLAM camera when it is absent).
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "dataset_sequence.hpp"

namespace slaim::io::detail {

namespace fs = std::filesystem;

namespace {

// The sequences are renderings without capture times; frame n is stamped n / 30 s so that
// rates (RPE per second) read as they would for a 30 Hz camera.
constexpr double kNominalFrameRate = 30.0;

struct ReplicaCamera {
  Intrinsics intrinsics{1200, 680, 600.0, 600.0, 599.5, 339.5};
  double depth_scale = 6553.5;
};

ReplicaCamera read_camera(const fs::path& root) {
  ReplicaCamera camera;
  fs::path file;
  for (const fs::path& candidate : {root / "cam_params.json", root.parent_path() / "cam_params.json"})
    if (fs::exists(candidate)) {
      file = candidate;
      break;
    }
  if (file.empty()) return camera;
  std::ifstream in(file);
  nlohmann::json json;
  try {
    in >> json;
    const nlohmann::json& c = json.at("camera");
    camera.intrinsics.width = c.at("w").get<uint32_t>();
    camera.intrinsics.height = c.at("h").get<uint32_t>();
    camera.intrinsics.fx = c.at("fx").get<double>();
    camera.intrinsics.fy = c.at("fy").get<double>();
    camera.intrinsics.cx = c.at("cx").get<double>();
    camera.intrinsics.cy = c.at("cy").get<double>();
    camera.depth_scale = c.at("scale").get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(file.string() + ": expected {\"camera\": {\"w\", \"h\", \"fx\", \"fy\", \"cx\", \"cy\", "
                                             "\"scale\"}}: " + e.what());
  }
  if (camera.intrinsics.width == 0 || camera.intrinsics.height == 0 || !(camera.intrinsics.fx > 0) ||
      !(camera.intrinsics.fy > 0) || !(camera.depth_scale > 0))
    throw std::runtime_error(file.string() + ": camera size, focal lengths and scale must be positive");
  return camera;
}

std::vector<Eigen::Isometry3d> read_trajectory(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": file does not exist or cannot be opened");
  std::vector<Eigen::Isometry3d> poses;
  std::string line;
  size_t line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream fields(line);
    Eigen::Matrix4d matrix;
    for (int i = 0; i < 16; ++i)
      if (!(fields >> matrix(i / 4, i % 4)))
        throw std::runtime_error(file.string() + ":" + std::to_string(line_number) +
                                 ": expected 16 numbers (a row-major 4x4 matrix)");
    poses.push_back(to_isometry(matrix, file.string() + ":" + std::to_string(line_number)));
  }
  return poses;
}

}  // namespace

SequenceDescription describe_replica(const DatasetOptions& options) {
  const fs::path& root = options.path;
  const fs::path results = root / "results";
  if (!fs::is_directory(results)) throw std::runtime_error(results.string() + ": folder does not exist");
  const auto colour = numbered_files(results, "frame", ".jpg");
  if (colour.empty()) throw std::runtime_error(results.string() + ": no frame*.jpg images");
  const std::vector<Eigen::Isometry3d> poses = read_trajectory(root / "traj.txt");
  const ReplicaCamera camera = read_camera(root);

  SequenceDescription description;
  description.name = "replica:" + fs::absolute(root).lexically_normal().filename().string();
  description.root = root;
  description.intrinsics = camera.intrinsics;
  description.depth_scale = camera.depth_scale;
  for (size_t i = 0; i < colour.size(); ++i) {
    const auto& [number, rgb_path] = colour[i];
    if (number != static_cast<long long>(i))
      throw std::runtime_error(results.string() + ": frame numbers are not consecutive: expected frame " +
                               std::to_string(i) + ", found " + rgb_path.filename().string());
    if (i >= poses.size())
      throw std::runtime_error((root / "traj.txt").string() + ": has " + std::to_string(poses.size()) +
                               " poses for " + std::to_string(colour.size()) + " frames");
    std::string digits = rgb_path.stem().string().substr(5);
    FrameRecord record;
    record.rgb = rgb_path;
    record.depth = results / ("depth" + digits + ".png");
    record.timestamp = static_cast<double>(number) / kNominalFrameRate;
    record.pose = poses[i];
    description.frames.push_back(std::move(record));
  }
  return description;
}

}  // namespace slaim::io::detail
