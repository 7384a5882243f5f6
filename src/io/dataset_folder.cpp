// A plain folder for a user's own camera: colour/ and depth/ images paired by file name,
// camera.yaml with the intrinsics and the depth scale, optionally groundtruth.txt (TUM format).
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <stdexcept>

#include "dataset_sequence.hpp"
#include "slaim/io/config.hpp"

namespace slaim::io::detail {

namespace fs = std::filesystem;

namespace {

constexpr size_t kNamesInMessage = 5;

bool has_extension(const fs::path& path, std::initializer_list<const char*> extensions) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* e : extensions)
    if (extension == e) return true;
  return false;
}

std::map<std::string, fs::path> images_by_stem(const fs::path& folder, std::initializer_list<const char*> extensions) {
  std::map<std::string, fs::path> images;
  for (const auto& entry : fs::directory_iterator(folder)) {
    if (!entry.is_regular_file() || !has_extension(entry.path(), extensions)) continue;
    auto [it, inserted] = images.emplace(entry.path().stem().string(), entry.path());
    if (!inserted)
      throw std::runtime_error(folder.string() + ": two images named '" + it->first + "' (" +
                               it->second.filename().string() + ", " + entry.path().filename().string() + ")");
  }
  return images;
}

bool parse_seconds(const std::string& text, double& value) {
  char* end = nullptr;
  value = std::strtod(text.c_str(), &end);
  return end != text.c_str() && *end == '\0' && std::isfinite(value);
}

}  // namespace

FolderCamera read_folder_camera(const fs::path& file) {
  if (!fs::exists(file)) throw std::runtime_error(file.string() + ": camera file does not exist");
  Config config = Config::load(file);
  ConfigReader reader(config);
  FolderCamera camera;
  for (const char* key : {"width", "height", "fx", "fy", "cx", "cy", "depth_scale"}) reader.require(key);
  reader.read("width", camera.intrinsics.width, Range{1, 65536});
  reader.read("height", camera.intrinsics.height, Range{1, 65536});
  reader.read("fx", camera.intrinsics.fx, Range::positive());
  reader.read("fy", camera.intrinsics.fy, Range::positive());
  reader.read("cx", camera.intrinsics.cx);
  reader.read("cy", camera.intrinsics.cy);
  reader.read("depth_scale", camera.depth_scale, Range::positive());
  std::vector<double> distortion;
  if (reader.read("distortion", distortion, Range::any(), 5))
    camera.distortion = Distortion{distortion[0], distortion[1], distortion[2], distortion[3], distortion[4]};
  reader.read("fps", camera.fps, Range::positive());
  std::string timestamps = "index";
  reader.read_enum("timestamps", timestamps,
                   std::vector<std::pair<std::string, std::string>>{{"index", "index"}, {"names", "names"}});
  camera.timestamps_from_names = timestamps == "names";
  reader.reject_unknown_keys();
  return camera;
}

namespace {

std::string first_names(const std::vector<std::string>& names) {
  std::string text;
  for (size_t i = 0; i < std::min(names.size(), kNamesInMessage); ++i) text += (i ? ", " : "") + names[i];
  if (names.size() > kNamesInMessage) text += ", ...";
  return text;
}

}  // namespace

SequenceDescription describe_folder(const DatasetOptions& options) {
  const fs::path& root = options.path;
  fs::path colour_folder = root / "colour";
  if (!fs::is_directory(colour_folder) && fs::is_directory(root / "color")) colour_folder = root / "color";
  const fs::path depth_folder = root / "depth";
  if (!fs::is_directory(colour_folder)) throw std::runtime_error(colour_folder.string() + ": folder does not exist");
  if (!fs::is_directory(depth_folder)) throw std::runtime_error(depth_folder.string() + ": folder does not exist");
  const FolderCamera camera = read_folder_camera(root / "camera.yaml");

  const auto colour = images_by_stem(colour_folder, {".png", ".jpg", ".jpeg"});
  const auto depth = images_by_stem(depth_folder, {".png"});
  if (colour.empty()) throw std::runtime_error(colour_folder.string() + ": no .png or .jpg images");

  struct Pair {
    std::string stem;
    double order;
  };
  std::vector<Pair> pairs;
  bool all_numeric = true;
  for (const auto& [stem, path] : colour) {
    if (!depth.count(stem))
      throw std::runtime_error(path.string() + ": no depth image " + (depth_folder / (stem + ".png")).string());
    double number = 0;
    all_numeric = all_numeric && parse_seconds(stem, number);
    pairs.push_back({stem, number});
  }
  if (camera.timestamps_from_names && !all_numeric)
    throw std::runtime_error((root / "camera.yaml").string() +
                             ": key 'timestamps': 'names' needs every image name to be a number of seconds");
  // Numbered names (0, 1, ..., 10) sort by value, others by name.
  if (all_numeric)
    std::stable_sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) { return a.order < b.order; });

  Trajectory ground_truth;
  if (fs::exists(root / "groundtruth.txt")) {
    ground_truth = read_tum_trajectory(root / "groundtruth.txt");
    std::stable_sort(ground_truth.begin(), ground_truth.end(),
                     [](const StampedPose& a, const StampedPose& b) { return a.timestamp < b.timestamp; });
  }

  SequenceDescription description;
  description.name = "folder:" + fs::absolute(root).lexically_normal().filename().string();
  description.root = root;
  description.intrinsics = camera.intrinsics;
  description.distortion = camera.distortion;
  description.depth_scale = camera.depth_scale;
  for (size_t i = 0; i < pairs.size(); ++i) {
    FrameRecord record;
    record.rgb = colour.at(pairs[i].stem);
    record.depth = depth.at(pairs[i].stem);
    record.timestamp = camera.timestamps_from_names ? pairs[i].order : static_cast<double>(i) / camera.fps;
    if (!ground_truth.empty())
      record.pose = interpolate_pose(ground_truth, record.timestamp, 2 * options.association_tolerance);
    description.frames.push_back(std::move(record));
  }
  std::vector<std::string> unpaired_depth;
  for (const auto& [stem, path] : depth)
    if (!colour.count(stem)) unpaired_depth.push_back(path.filename().string());
  if (!unpaired_depth.empty())
    description.warnings.push_back(depth_folder.string() + ": " + std::to_string(unpaired_depth.size()) +
                                   " depth images without a colour image are ignored: " + first_names(unpaired_depth));
  return description;
}

}  // namespace slaim::io::detail
