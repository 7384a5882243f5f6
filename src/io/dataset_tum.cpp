// TUM RGB-D benchmark layout: rgb.txt and depth.txt list "timestamp file" lines, colour and
// depth are captured unsynchronised at 30 Hz each and paired by timestamp (see
// pair_colour_with_depth), depth is value / 5000, groundtruth.txt (optional) holds
// motion-capture poses at about 100 Hz.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <limits>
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

// Colour frames on each side of a frame whose nearest-depth offsets give its streams' offset.
constexpr size_t kOffsetWindow = 15;

}  // namespace

std::vector<std::optional<size_t>> pair_colour_with_depth(const std::vector<ListedFile>& colour,
                                                          const std::vector<ListedFile>& depth, double tolerance) {
  // The two streams run at the same rate with a phase between them that drifts slowly. Where
  // that phase is near half a frame, the nearest depth flips between the one before and the
  // one after, and two colour frames take the same depth image (11 of the first 150 frames of
  // fr1/xyz). Pairing with the depth nearest to the colour time plus the local median offset
  // keeps one phase.
  std::vector<double> nearest_offset(colour.size(), std::numeric_limits<double>::quiet_NaN());
  for (size_t i = 0; i < colour.size(); ++i) {
    const double offset = depth[nearest(depth, colour[i].timestamp)].timestamp - colour[i].timestamp;
    if (std::abs(offset) <= tolerance) nearest_offset[i] = offset;
  }
  std::vector<std::optional<size_t>> paired(colour.size());
  std::vector<double> window;
  for (size_t i = 0; i < colour.size(); ++i) {
    if (std::isnan(nearest_offset[i])) continue;
    window.clear();
    const size_t first = i > kOffsetWindow ? i - kOffsetWindow : 0;
    for (size_t j = first; j < std::min(colour.size(), i + kOffsetWindow + 1); ++j)
      if (!std::isnan(nearest_offset[j])) window.push_back(nearest_offset[j]);
    std::nth_element(window.begin(), window.begin() + window.size() / 2, window.end());
    const double stream_offset = window[window.size() / 2];
    size_t chosen = nearest(depth, colour[i].timestamp + stream_offset);
    if (std::abs(depth[chosen].timestamp - colour[i].timestamp) > tolerance)
      chosen = nearest(depth, colour[i].timestamp);
    paired[i] = chosen;
  }
  return paired;
}

namespace {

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
  const std::vector<std::optional<size_t>> paired = pair_colour_with_depth(colour, depth, options.association_tolerance);
  for (size_t i = 0; i < colour.size(); ++i) {
    if (!paired[i]) {
      ++unpaired;
      continue;
    }
    const ListedFile& c = colour[i];
    const ListedFile& d = depth[*paired[i]];
    FrameRecord record;
    record.rgb = c.path;
    record.depth = d.path;
    record.timestamp = c.timestamp;
    record.depth_time_offset = d.timestamp - c.timestamp;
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
