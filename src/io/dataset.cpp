#include "slaim/io/dataset.hpp"

#include <algorithm>
#include <map>
#include <mutex>
#include <stdexcept>

#include "dataset_sequence.hpp"
#include "slaim/io/config.hpp"

namespace slaim::io {

namespace {

const std::vector<std::pair<std::string, DatasetType>>& type_names() {
  static const std::vector<std::pair<std::string, DatasetType>> names{{"tum", DatasetType::tum},
                                                                      {"replica", DatasetType::replica},
                                                                      {"scannet", DatasetType::scannet},
                                                                      {"folder", DatasetType::folder},
                                                                      {"synthetic", DatasetType::synthetic}};
  return names;
}

struct FactoryRegistry {
  std::mutex mutex;
  std::map<DatasetType, DatasetFactory> factories;
};

FactoryRegistry& registry() {
  static FactoryRegistry instance;
  return instance;
}

}  // namespace

std::string_view dataset_type_name(DatasetType type) {
  for (const auto& [name, value] : type_names())
    if (value == type) return name;
  return "unknown";
}

void DatasetOptions::read(ConfigReader& reader, const std::string& prefix) {
  const std::string p = prefix + ".";
  reader.read_enum(p + "type", type, type_names());
  reader.require(p + "path");
  reader.read_path(p + "path", path);
  reader.read(p + "first_frame", first_frame);
  reader.read(p + "stride", stride, Range::at_least(1));
  reader.read(p + "max_frames", max_frames);
  reader.read(p + "crop", crop, Range{0, 4096});
  reader.read(p + "depth_scale", depth_scale, Range::positive());
  reader.read(p + "association_tolerance", association_tolerance, Range{0.0, 1.0, true});
  reader.read_enum(p + "camera", camera, std::vector<std::pair<std::string, std::string>>{
                                             {"fr1", "fr1"}, {"fr2", "fr2"}, {"fr3", "fr3"}});
}

void register_dataset_factory(DatasetType type, DatasetFactory factory) {
  std::lock_guard lock(registry().mutex);
  registry().factories[type] = std::move(factory);
}

std::unique_ptr<Dataset> open_dataset(const DatasetOptions& options) {
  {
    std::lock_guard lock(registry().mutex);
    auto it = registry().factories.find(options.type);
    if (it != registry().factories.end()) return it->second(options);
  }
  if (options.type == DatasetType::synthetic)
    throw std::runtime_error("dataset type 'synthetic' has no loader registered in this program");
  if (options.path.empty()) throw std::runtime_error("dataset.path is empty");
  if (!std::filesystem::is_directory(options.path))
    throw std::runtime_error(options.path.string() + ": dataset folder does not exist");
  switch (options.type) {
    case DatasetType::tum: return detail::make_sequence_dataset(detail::describe_tum(options), options);
    case DatasetType::replica: return detail::make_sequence_dataset(detail::describe_replica(options), options);
    case DatasetType::scannet: return detail::make_sequence_dataset(detail::describe_scannet(options), options);
    case DatasetType::folder: return detail::make_sequence_dataset(detail::describe_folder(options), options);
    case DatasetType::synthetic: break;
  }
  throw std::runtime_error("unknown dataset type " + std::to_string(static_cast<int>(options.type)));
}

std::optional<Eigen::Isometry3d> interpolate_pose(const Trajectory& sorted, double timestamp, double max_gap) {
  auto after = std::lower_bound(sorted.begin(), sorted.end(), timestamp,
                                [](const StampedPose& pose, double t) { return pose.timestamp < t; });
  if (after == sorted.end()) return std::nullopt;
  if (after->timestamp == timestamp) return after->camera_to_world;
  if (after == sorted.begin()) return std::nullopt;
  auto before = std::prev(after);
  const double gap = after->timestamp - before->timestamp;
  if (gap > max_gap) return std::nullopt;
  const double s = (timestamp - before->timestamp) / gap;
  Eigen::Quaterniond q0(before->camera_to_world.rotation()), q1(after->camera_to_world.rotation());
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = q0.slerp(s, q1).normalized().toRotationMatrix();
  pose.translation() = (1 - s) * before->camera_to_world.translation() + s * after->camera_to_world.translation();
  return pose;
}

TumCamera tum_camera(std::string_view camera) {
  auto make = [](double fx, double fy, double cx, double cy, Distortion d) {
    TumCamera c;
    c.intrinsics = Intrinsics{640, 480, fx, fy, cx, cy};
    c.distortion = d;
    return c;
  };
  if (camera == "fr1") return make(517.3, 516.5, 318.6, 255.3, {0.2624, -0.9531, -0.0054, 0.0026, 1.1633});
  if (camera == "fr2") return make(520.9, 521.0, 325.1, 249.7, {0.2312, -0.7849, -0.0033, -0.0001, 0.9172});
  if (camera == "fr3") return make(535.4, 539.2, 320.1, 247.6, {});
  throw std::invalid_argument("unknown TUM camera '" + std::string(camera) + "': expected fr1, fr2 or fr3");
}

}  // namespace slaim::io
