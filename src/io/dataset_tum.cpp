// TUM RGB-D benchmark layout: rgb.txt and depth.txt list "timestamp file" lines, colour and
// depth are captured unsynchronised and paired by nearest timestamp, depth is value / 5000,
// groundtruth.txt (optional) holds motion-capture poses at about 100 Hz.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "dataset_sequence.hpp"
#include "slaim/io/file.hpp"
#include "slaim/io/trajectory.hpp"

namespace slaim::io::detail {

namespace fs = std::filesystem;

namespace {

constexpr double kTumDepthScale = 5000.0;

}  // namespace

std::vector<ListedFile> read_tum_file_list(const fs::path& list) {
  std::vector<ListedFile> files;
  for_each_data_line(list, [&](std::istringstream& fields, size_t line_number) {
    double timestamp = 0;
    std::string name;
    if (!(fields >> timestamp >> name) || !std::isfinite(timestamp))
      throw std::runtime_error(list.string() + ":" + std::to_string(line_number) + ": expected 'timestamp filename'");
    files.push_back({timestamp, list.parent_path() / name});
  });
  if (files.empty()) throw std::runtime_error(list.string() + ": lists no images");
  std::stable_sort(files.begin(), files.end(),
                   [](const ListedFile& a, const ListedFile& b) { return a.timestamp < b.timestamp; });
  return files;
}

namespace {

std::string detect_camera(const fs::path& folder) {
  std::string name = fs::absolute(folder).lexically_normal().filename().string();
  if (name.empty()) name = fs::absolute(folder).lexically_normal().parent_path().filename().string();
  std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* digit : {"1", "2", "3"}) {
    if (name.find(std::string("freiburg") + digit) != std::string::npos ||
        name.find(std::string("fr") + digit) != std::string::npos)
      return std::string("fr") + digit;
  }
  throw std::runtime_error(folder.string() + ": cannot tell the TUM camera from the folder name '" + name +
                           "': set dataset.camera to fr1, fr2 or fr3");
}

// Index of the entry nearest to `timestamp` in a time-sorted list.
size_t nearest(const std::vector<ListedFile>& files, double timestamp) {
  auto after = std::lower_bound(files.begin(), files.end(), timestamp,
                                [](const ListedFile& f, double t) { return f.timestamp < t; });
  if (after == files.end()) return files.size() - 1;
  if (after == files.begin()) return 0;
  auto before = std::prev(after);
  return static_cast<size_t>((timestamp - before->timestamp <= after->timestamp - timestamp ? before : after) -
                             files.begin());
}

std::string seconds_text(double seconds) {
  std::ostringstream out;
  out << seconds << " s";
  return out.str();
}

}  // namespace

SequenceDescription describe_tum(const DatasetOptions& options) {
  const fs::path& root = options.path;
  const std::vector<ListedFile> colour = read_tum_file_list(root / "rgb.txt");
  const std::vector<ListedFile> depth = read_tum_file_list(root / "depth.txt");

  Trajectory ground_truth;
  if (fs::exists(root / "groundtruth.txt")) {
    ground_truth = read_tum_trajectory(root / "groundtruth.txt");
    std::stable_sort(ground_truth.begin(), ground_truth.end(),
                     [](const StampedPose& a, const StampedPose& b) { return a.timestamp < b.timestamp; });
  }

  const std::string camera = options.camera.empty() ? detect_camera(root) : options.camera;
  const TumCamera parameters = tum_camera(camera);

  SequenceDescription description;
  description.name = "tum:" + fs::absolute(root).lexically_normal().filename().string();
  description.root = root;
  description.intrinsics = parameters.intrinsics;
  description.distortion = parameters.distortion;
  description.depth_scale = kTumDepthScale;
  size_t unpaired = 0;
  for (const ListedFile& c : colour) {
    const ListedFile& d = depth[nearest(depth, c.timestamp)];
    if (std::abs(d.timestamp - c.timestamp) > options.association_tolerance) {
      ++unpaired;
      continue;
    }
    FrameRecord record;
    record.rgb = c.path;
    record.depth = d.path;
    record.timestamp = c.timestamp;
    if (!ground_truth.empty())
      // Both mocap samples around the frame within the tolerance of it.
      record.pose = interpolate_pose(ground_truth, c.timestamp, 2 * options.association_tolerance);
    description.frames.push_back(std::move(record));
  }
  if (description.frames.empty())
    throw std::runtime_error(root.string() + ": no colour image of rgb.txt has a depth image within " +
                             seconds_text(options.association_tolerance) + " in depth.txt");
  if (unpaired)
    description.warnings.push_back(root.string() + ": " + std::to_string(unpaired) + " of " +
                                   std::to_string(colour.size()) + " colour images have no depth image within " +
                                   seconds_text(options.association_tolerance) + " and are skipped");
  return description;
}

}  // namespace slaim::io::detail
