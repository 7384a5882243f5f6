// ScanNet as its SensReader exports it: color/<n>.jpg (1296x968, resized here to the depth
// size), depth/<n>.png (value / 1000), pose/<n>.txt (4x4 camera-to-world, -inf where the
// reconstruction lost track), intrinsic/intrinsic_depth.txt (4x4, the camera of the depth).
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "dataset_sequence.hpp"

namespace slaim::io::detail {

namespace fs = std::filesystem;

namespace {

constexpr double kScanNetDepthScale = 1000.0;
constexpr double kScanNetFrameRate = 30.0;  // frames carry no times; n / 30 s is their capture rate
constexpr size_t kSkippedNamesInWarning = 5;

Intrinsics read_intrinsics(const fs::path& root, const fs::path& first_colour, const fs::path& first_depth) {
  const fs::path depth_file = root / "intrinsic" / "intrinsic_depth.txt";
  const fs::path colour_file = root / "intrinsic" / "intrinsic_color.txt";
  Intrinsics intrinsics;  // size 0: the sequence takes it from the first depth image
  if (fs::exists(depth_file)) {
    Eigen::MatrixXd k = read_matrix_file(depth_file, 4, 4);
    intrinsics.fx = k(0, 0), intrinsics.fy = k(1, 1), intrinsics.cx = k(0, 2), intrinsics.cy = k(1, 2);
  } else if (fs::exists(colour_file)) {
    // Only the colour camera is known: scale it to the depth image the colour is resized to.
    Eigen::MatrixXd k = read_matrix_file(colour_file, 4, 4);
    check_image_file(first_colour);
    check_image_file(first_depth);
    cv::Mat colour = cv::imread(first_colour.string(), cv::IMREAD_COLOR);
    cv::Mat depth = cv::imread(first_depth.string(), cv::IMREAD_UNCHANGED);
    if (colour.empty()) throw std::runtime_error(first_colour.string() + ": cannot decode image (corrupt file?)");
    if (depth.empty()) throw std::runtime_error(first_depth.string() + ": cannot decode image (corrupt file?)");
    const double sx = double(depth.cols) / colour.cols, sy = double(depth.rows) / colour.rows;
    intrinsics.fx = k(0, 0) * sx, intrinsics.fy = k(1, 1) * sy;
    intrinsics.cx = (k(0, 2) + 0.5) * sx - 0.5, intrinsics.cy = (k(1, 2) + 0.5) * sy - 0.5;
  } else {
    throw std::runtime_error(depth_file.string() + ": file does not exist (nor intrinsic_color.txt)");
  }
  if (!(intrinsics.fx > 0) || !(intrinsics.fy > 0))
    throw std::runtime_error((root / "intrinsic").string() + ": focal lengths must be positive");
  return intrinsics;
}

}  // namespace

SequenceDescription describe_scannet(const DatasetOptions& options) {
  const fs::path& root = options.path;
  for (const char* folder : {"color", "depth", "pose"})
    if (!fs::is_directory(root / folder)) throw std::runtime_error((root / folder).string() + ": folder does not exist");
  const auto colour = numbered_files(root / "color", "", ".jpg");
  if (colour.empty()) throw std::runtime_error((root / "color").string() + ": no <n>.jpg images");

  SequenceDescription description;
  description.name = "scannet:" + fs::absolute(root).lexically_normal().filename().string();
  description.root = root;
  description.depth_scale = kScanNetDepthScale;
  description.resize_colour_to_depth = true;
  std::vector<std::string> skipped;
  for (const auto& [number, rgb_path] : colour) {
    const std::string stem = rgb_path.stem().string();
    const fs::path pose_file = root / "pose" / (stem + ".txt");
    if (!fs::exists(pose_file)) throw std::runtime_error(pose_file.string() + ": file does not exist");
    const Eigen::Matrix4d matrix = read_matrix_file(pose_file, 4, 4);
    if (!is_finite(matrix)) {
      skipped.push_back(stem);
      continue;
    }
    FrameRecord record;
    record.rgb = rgb_path;
    record.depth = root / "depth" / (stem + ".png");
    record.timestamp = static_cast<double>(number) / kScanNetFrameRate;
    record.pose = to_isometry(matrix, pose_file.string());
    description.frames.push_back(std::move(record));
  }
  if (description.frames.empty())
    throw std::runtime_error((root / "pose").string() + ": no frame has a valid pose");
  if (!skipped.empty()) {
    std::string names;
    for (size_t i = 0; i < std::min(skipped.size(), kSkippedNamesInWarning); ++i) names += (i ? ", " : "") + skipped[i];
    if (skipped.size() > kSkippedNamesInWarning) names += ", ...";
    description.warnings.push_back(root.string() + ": skipped " + std::to_string(skipped.size()) +
                                   " frames with invalid (non-finite) poses: " + names);
  }
  description.intrinsics = read_intrinsics(root, description.frames.front().rgb, description.frames.front().depth);
  return description;
}

}  // namespace slaim::io::detail
