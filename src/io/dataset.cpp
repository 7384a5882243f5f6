#include "slaim/io/dataset.hpp"

#include <algorithm>
#include <chrono>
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

// The synthetic room as a dataset whose frames are ray traced on demand.
class SyntheticDataset : public Dataset {
 public:
  explicit SyntheticDataset(const SyntheticSceneOptions& options) : scene_(options) {}
  size_t size() const override { return scene_.options().frames; }
  Frame frame(size_t i) const override { return scene_.render(static_cast<uint32_t>(i)); }
  Intrinsics intrinsics() const override { return scene_.intrinsics(); }
  Distortion distortion() const override { return {}; }
  std::optional<Trajectory> ground_truth() const override { return scene_.trajectory(); }
  std::string name() const override { return "synthetic"; }
  std::optional<Mesh> ground_truth_mesh() const override { return scene_.mesh(); }

 private:
  SyntheticScene scene_;
};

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
  reader.read("synthetic.width", synthetic.width, Range{16, 4096});
  reader.read("synthetic.height", synthetic.height, Range{16, 4096});
  reader.read("synthetic.frames", synthetic.frames, Range{1, 100000});
  reader.read("synthetic.depth_noise", synthetic.depth_noise, Range::non_negative());
  reader.read("synthetic.hole_fraction", synthetic.hole_fraction, Range::unit_interval());
  reader.read("synthetic.seed", synthetic.seed);
}

std::unique_ptr<Dataset> open_dataset(const DatasetOptions& options) {
  if (options.type == DatasetType::synthetic) {
    SyntheticSceneOptions scene = options.synthetic;
    if (options.max_frames > 0) scene.frames = std::min(scene.frames, options.max_frames);
    return std::make_unique<SyntheticDataset>(scene);
  }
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

FrameReader::FrameReader(const Dataset& dataset) : dataset_(dataset) { start_reading(); }

// A read still going when the caller stops early is waited for (its frame and any error
// dropped): it uses the dataset, which may go right after the reader.
FrameReader::~FrameReader() {
  if (reading_.valid()) reading_.wait();
}

void FrameReader::start_reading() {
  if (done()) return;
  reading_ = std::async(std::launch::async, [this, i = next_] { return dataset_.frame(i); });
}

Frame FrameReader::next() {
  if (done()) throw std::out_of_range("FrameReader::next: all " + std::to_string(dataset_.size()) + " frames were read");
  if (!reading_.valid()) throw std::logic_error("FrameReader::next: frame " + std::to_string(next_) + " failed to read");
  const auto start = std::chrono::steady_clock::now();
  // get() leaves the future empty, so a frame that failed is not read again.
  Frame frame = reading_.get();
  waited_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ++next_;
  start_reading();
  return frame;
}

}  // namespace slaim::io
