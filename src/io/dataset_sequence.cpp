#include "dataset_sequence.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "slaim/gpu/limits.hpp"

namespace slaim::io::detail {

namespace fs = std::filesystem;

namespace {

std::string size_text(int width, int height) { return std::to_string(width) + "x" + std::to_string(height); }

std::string describe_mat(const cv::Mat& image) {
  const char* depth = image.depth() == CV_8U ? "8-bit" : image.depth() == CV_16U ? "16-bit" : "non-integer";
  return std::string(depth) + " " + std::to_string(image.channels()) + "-channel";
}

cv::Mat read_image(const fs::path& path, int flags) {
  cv::Mat image = cv::imread(path.string(), flags);
  if (image.empty()) {
    check_image_file(path);  // names a missing or truncated file precisely
    throw std::runtime_error(path.string() + ": cannot decode image (corrupt file?)");
  }
  return image;
}

// Median depth of a first frame that any indoor RGB-D sequence falls inside.
constexpr double kMedianDepthRange[2] = {0.05, 100.0};
// RGB-D sensors measure a few metres (about 10 m at most); more than this share of a first
// frame's valid pixels beyond this depth means the depth is read at the wrong scale.
constexpr double kPlausibleDepth = 50.0;
constexpr double kBeyondPlausibleFraction = 0.05;
// A sensor that clips its range writes its largest code (65535 for 16 bits, or a maximum of its
// own) for everything beyond: such a pile-up of valid pixels on the frame's largest value, above
// a spread of smaller values, is a saturated reading, not a scene. (A frame of one value only is
// not a pile-up: synthetic and test images are flat.)
constexpr double kRawMaximum = 65535.0;
constexpr double kRawMaximumFraction = 0.05;
constexpr double kPileUpFraction = 0.5;
// Host bytes per pixel of a frame and its keyframe pyramid, and headroom for a few of them.
constexpr uint64_t kHostBytesPerPixel = 64;
constexpr double kBelowPileUpFraction = 0.1;

class SequenceDataset final : public Dataset {
 public:
  SequenceDataset(SequenceDescription description, const DatasetOptions& options)
      : description_(std::move(description)), crop_(options.crop) {
    if (options.depth_scale) description_.depth_scale = *options.depth_scale;
    if (!(description_.depth_scale > 0))
      throw std::runtime_error(description_.root.string() + ": depth scale must be positive");
    const size_t total = description_.frames.size();
    if (options.stride == 0) throw std::runtime_error("dataset.stride must be at least 1");
    for (size_t i = options.first_frame; i < total; i += options.stride) {
      if (options.max_frames && selected_.size() == options.max_frames) break;
      selected_.push_back(i);
    }
    if (selected_.empty())
      throw std::runtime_error(description_.root.string() + ": no frames selected (first_frame " +
                               std::to_string(options.first_frame) + " of " + std::to_string(total) + " frames)");
    std::vector<std::pair<ImageSize, ImageSize>> sizes;  // colour, depth
    for (size_t i : selected_)
      sizes.emplace_back(check_image_file(description_.frames[i].rgb), check_image_file(description_.frames[i].depth));
    Intrinsics& raw = description_.intrinsics;
    if (raw.width == 0 || raw.height == 0) {
      raw.width = static_cast<uint32_t>(sizes[0].second.width);
      raw.height = static_cast<uint32_t>(sizes[0].second.height);
    }
    // Every frame's size, from its header, so that a wrong one stops the run before it starts.
    const ImageSize expected{static_cast<int>(raw.width), static_cast<int>(raw.height)};
    const ImageSize first_colour = sizes[0].first;
    for (size_t k = 0; k < selected_.size(); ++k) {
      const FrameRecord& record = description_.frames[selected_[k]];
      const auto [colour, depth] = sizes[k];
      if (depth.width != expected.width || depth.height != expected.height)
        throw std::runtime_error(record.depth.string() + ": expected " + size_text(expected.width, expected.height) +
                                 ", got " + size_text(depth.width, depth.height));
      const ImageSize colour_expected = description_.resize_colour_to_depth ? first_colour : expected;
      if (colour.width != colour_expected.width || colour.height != colour_expected.height)
        throw std::runtime_error(record.rgb.string() + ": expected " +
                                 size_text(colour_expected.width, colour_expected.height) + ", got " +
                                 size_text(colour.width, colour.height));
    }
    // A frame holds its decoded images (about 12 bytes a pixel), a keyframe its pyramid too
    // (about 22 more): a header giving an enormous size must not reach the decoder.
    gpu::check_host_demand(uint64_t(raw.width) * raw.height * kHostBytesPerPixel,
                           description_.frames[selected_[0]].depth.string() + ": a frame of " +
                               size_text(static_cast<int>(raw.width), static_cast<int>(raw.height)));
    if (2 * crop_ >= raw.width || 2 * crop_ >= raw.height)
      throw std::runtime_error("dataset.crop " + std::to_string(crop_) + " leaves nothing of " +
                               size_text(static_cast<int>(raw.width), static_cast<int>(raw.height)) + " images");
    if (description_.distortion.any()) {
      const Distortion& d = description_.distortion;
      cv::Matx33d camera(raw.fx, 0, raw.cx, 0, raw.fy, raw.cy, 0, 0, 1);
      cv::Vec<double, 5> coefficients(d.k1, d.k2, d.p1, d.p2, d.k3);
      // The undistorted images keep the raw camera matrix, so the intrinsics stay as listed.
      cv::initUndistortRectifyMap(camera, coefficients, cv::noArray(), camera,
                                  cv::Size(static_cast<int>(raw.width), static_cast<int>(raw.height)), CV_32FC1,
                                  undistort_x_, undistort_y_);
    }
    intrinsics_ = raw;
    intrinsics_.width -= 2 * crop_;
    intrinsics_.height -= 2 * crop_;
    intrinsics_.cx -= crop_;
    intrinsics_.cy -= crop_;
    // Decodes, so a wrong size or format is reported before the run starts.
    check_first_frame_depth(frame(0));
    for (const std::string& warning : description_.warnings) std::fprintf(stderr, "slaim: warning: %s\n", warning.c_str());
  }

  size_t size() const override { return selected_.size(); }

  // A depth scale off by a power of ten (millimetres read as TUM's fifths of a millimetre,
  // say) puts the scene kilometres or millimetres away; the median depth shows it. Depth far
  // beyond what a sensor measures, or piled up on the largest value a sensor writes when it
  // saturates, shows a wrong scale or a reading that cannot be mapped.
  void check_first_frame_depth(const Frame& first) const {
    std::vector<float> valid;
    for (float d : first.depth)
      if (d > 0) valid.push_back(d);
    if (valid.empty()) return;
    const double scale = description_.depth_scale;
    auto fail = [&](const std::string& problem) {
      std::ostringstream message;
      message << first.depth_path << ": depth scale " << scale << " (raw units per metre) gives " << problem
              << ": check dataset.depth_scale";
      throw std::runtime_error(message.str());
    };
    auto percent = [](double fraction) {
      std::ostringstream text;
      text << std::lround(100 * fraction) << " %";
      return text.str();
    };
    std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
    const double median = valid[valid.size() / 2];
    if (median < kMedianDepthRange[0] || median > kMedianDepthRange[1]) {
      std::ostringstream problem;
      problem << "a median depth of " << median << " m, expected " << kMedianDepthRange[0] << " to "
              << kMedianDepthRange[1] << " m";
      fail(problem.str());
    }
    const double count = double(valid.size());
    const double beyond = double(std::count_if(valid.begin(), valid.end(), [](float d) { return d > kPlausibleDepth; }));
    if (beyond / count > kBeyondPlausibleFraction) {
      std::ostringstream problem;
      problem << percent(beyond / count) << " of the valid pixels beyond " << kPlausibleDepth
              << " m, farther than an RGB-D sensor measures";
      fail(problem.str());
    }
    const float largest = *std::max_element(valid.begin(), valid.end());
    const double at_largest = double(std::count(valid.begin(), valid.end(), largest));
    const long raw_largest = std::lround(largest * scale);
    const bool raw_saturated = raw_largest >= kRawMaximum && at_largest / count > kRawMaximumFraction;
    const bool piled_up = at_largest / count > kPileUpFraction && (count - at_largest) / count > kBelowPileUpFraction;
    if (raw_saturated || piled_up) {
      std::ostringstream problem;
      problem << percent(at_largest / count) << " of the valid pixels at the frame's largest value, " << largest << " m (raw "
              << raw_largest << "): the sensor saturates there or depth is stored at another scale; mask such pixels "
              << "to 0 (no depth)";
      fail(problem.str());
    }
  }
  Intrinsics intrinsics() const override { return intrinsics_; }
  Distortion distortion() const override { return description_.distortion; }
  std::string name() const override { return description_.name; }
  std::vector<std::string> warnings() const override { return description_.warnings; }

  std::optional<Trajectory> ground_truth() const override {
    Trajectory trajectory;
    for (size_t i : selected_) {
      const FrameRecord& record = description_.frames[i];
      if (record.pose) trajectory.push_back(StampedPose{record.timestamp, *record.pose});
    }
    if (trajectory.empty()) return std::nullopt;
    return trajectory;
  }

  Frame frame(size_t i) const override {
    if (i >= selected_.size())
      throw std::out_of_range(description_.name + ": frame " + std::to_string(i) + " of " +
                              std::to_string(selected_.size()));
    const FrameRecord& record = description_.frames[selected_[i]];
    const Intrinsics& raw = description_.intrinsics;
    const cv::Size raw_size(static_cast<int>(raw.width), static_cast<int>(raw.height));

    cv::Mat depth_raw = read_image(record.depth, cv::IMREAD_UNCHANGED);
    if (depth_raw.depth() != CV_16U || depth_raw.channels() != 1)
      throw std::runtime_error(record.depth.string() + ": expected a 16-bit single-channel depth image, got " +
                               describe_mat(depth_raw));
    if (depth_raw.size() != raw_size)
      throw std::runtime_error(record.depth.string() + ": expected " + size_text(raw_size.width, raw_size.height) +
                               ", got " + size_text(depth_raw.cols, depth_raw.rows));
    cv::Mat colour = read_image(record.rgb, cv::IMREAD_COLOR);
    if (description_.resize_colour_to_depth && colour.size() != raw_size)
      cv::resize(colour, colour, raw_size, 0, 0, cv::INTER_AREA);
    if (colour.size() != raw_size)
      throw std::runtime_error(record.rgb.string() + ": expected " + size_text(raw_size.width, raw_size.height) +
                               ", got " + size_text(colour.cols, colour.rows));

    // Divided in double, so that a raw value a metre-multiple of the scale gives exact metres.
    cv::Mat depth(depth_raw.size(), CV_32F);
    const double scale = description_.depth_scale;
    for (int y = 0; y < depth_raw.rows; ++y) {
      const uint16_t* raw_row = depth_raw.ptr<uint16_t>(y);
      float* row = depth.ptr<float>(y);
      for (int x = 0; x < depth_raw.cols; ++x) row[x] = static_cast<float>(raw_row[x] / scale);
    }
    if (!undistort_x_.empty()) {
      cv::Mat undistorted_colour, undistorted_depth;
      cv::remap(colour, undistorted_colour, undistort_x_, undistort_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
      // Nearest neighbour: blending depth across an object's edge would invent surfaces.
      cv::remap(depth, undistorted_depth, undistort_x_, undistort_y_, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
      colour = undistorted_colour;
      depth = undistorted_depth;
    }
    const cv::Rect keep(static_cast<int>(crop_), static_cast<int>(crop_), static_cast<int>(intrinsics_.width),
                        static_cast<int>(intrinsics_.height));
    cv::Mat rgb;
    cv::cvtColor(colour(keep), rgb, cv::COLOR_BGR2RGB);
    cv::Mat depth_kept = depth(keep).clone();

    Frame frame;
    frame.index = static_cast<uint32_t>(i);
    frame.timestamp = record.timestamp;
    frame.depth_time_offset = record.depth_time_offset;
    frame.intrinsics = intrinsics_;
    frame.rgb.assign(rgb.data, rgb.data + rgb.total() * 3);
    frame.depth.assign(depth_kept.ptr<float>(), depth_kept.ptr<float>() + depth_kept.total());
    frame.ground_truth = record.pose;
    frame.rgb_path = record.rgb.string();
    frame.depth_path = record.depth.string();
    return frame;
  }

 private:
  SequenceDescription description_;
  uint32_t crop_;
  std::vector<size_t> selected_;
  Intrinsics intrinsics_;
  cv::Mat undistort_x_, undistort_y_;
};

bool tail_contains(const std::string& tail, const std::string& marker) {
  return tail.find(marker) != std::string::npos;
}

}  // namespace

std::unique_ptr<Dataset> make_sequence_dataset(SequenceDescription description, const DatasetOptions& options) {
  return std::make_unique<SequenceDataset>(std::move(description), options);
}

namespace {

uint32_t big_endian(const std::string& bytes, size_t at, size_t count) {
  uint32_t value = 0;
  for (size_t i = 0; i < count; ++i) value = (value << 8) | static_cast<unsigned char>(bytes[at + i]);
  return value;
}

// The frame size from a JPEG's start-of-frame segment, seeking from segment header to segment
// header (4 bytes each) so that large EXIF blocks before it are never read.
std::optional<ImageSize> jpeg_size(std::ifstream& in, uintmax_t bytes) {
  uintmax_t at = 2;
  std::string header(9, '\0');
  while (at + 9 <= bytes) {
    in.seekg(static_cast<std::streamoff>(at));
    if (!in.read(header.data(), 9)) return std::nullopt;
    if (static_cast<unsigned char>(header[0]) != 0xff) return std::nullopt;
    const unsigned marker = static_cast<unsigned char>(header[1]);
    if (marker == 0xff) {  // fill byte
      ++at;
      continue;
    }
    const bool start_of_frame = marker >= 0xc0 && marker <= 0xcf && marker != 0xc4 && marker != 0xc8 && marker != 0xcc;
    if (start_of_frame)
      return ImageSize{static_cast<int>(big_endian(header, 7, 2)), static_cast<int>(big_endian(header, 5, 2))};
    const uint32_t length = big_endian(header, 2, 2);
    if (length < 2) return std::nullopt;
    at += 2 + length;
  }
  return std::nullopt;
}

}  // namespace

ImageSize check_image_file(const fs::path& path) {
  std::error_code error;
  auto status = fs::status(path, error);
  if (error || !fs::exists(status)) throw std::runtime_error(path.string() + ": image file does not exist");
  if (!fs::is_regular_file(status)) throw std::runtime_error(path.string() + ": not a regular file");
  const uintmax_t bytes = fs::file_size(path);
  if (bytes == 0) throw std::runtime_error(path.string() + ": image file is empty");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open image file");
  // The signature and, for a PNG, its header chunk with the size.
  std::string head(static_cast<size_t>(std::min<uintmax_t>(24, bytes)), '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  // Encoders may pad after the end marker, so look for it near the end rather than at it.
  const uintmax_t tail_bytes = std::min<uintmax_t>(64, bytes);
  std::string tail(tail_bytes, '\0');
  in.seekg(static_cast<std::streamoff>(bytes - tail_bytes));
  in.read(tail.data(), static_cast<std::streamsize>(tail_bytes));
  if (!in) throw std::runtime_error(path.string() + ": cannot read image file");
  static const std::string png_signature("\x89PNG\r\n\x1a\n", 8);
  static const std::string png_end("IEND\xae\x42\x60\x82", 8);
  static const std::string jpeg_start("\xff\xd8\xff", 3);
  static const std::string jpeg_end("\xff\xd9", 2);
  if (head.compare(0, 8, png_signature) == 0) {
    if (!tail_contains(tail, png_end)) throw std::runtime_error(path.string() + ": truncated PNG (no IEND chunk)");
    if (head.size() < 24 || head.compare(12, 4, "IHDR") != 0)
      throw std::runtime_error(path.string() + ": damaged PNG (no IHDR chunk)");
    return ImageSize{static_cast<int>(big_endian(head, 16, 4)), static_cast<int>(big_endian(head, 20, 4))};
  }
  if (head.compare(0, 3, jpeg_start) == 0) {
    if (!tail_contains(tail, jpeg_end))
      throw std::runtime_error(path.string() + ": truncated JPEG (no end-of-image marker)");
    const std::optional<ImageSize> size = jpeg_size(in, bytes);
    if (!size) throw std::runtime_error(path.string() + ": damaged JPEG (no frame header)");
    return *size;
  }
  throw std::runtime_error(path.string() + ": not a PNG or JPEG image");
}

Eigen::MatrixXd read_matrix_file(const fs::path& path, int rows, int cols) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  Eigen::MatrixXd matrix(rows, cols);
  std::string token;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      if (!(in >> token))
        throw std::runtime_error(path.string() + ": expected " + std::to_string(rows * cols) + " numbers, got " +
                                 std::to_string(r * cols + c));
      // strtod, unlike operator>>, reads the "-inf" ScanNet writes for lost tracking.
      char* end = nullptr;
      matrix(r, c) = std::strtod(token.c_str(), &end);
      if (end == token.c_str() || *end != '\0')
        throw std::runtime_error(path.string() + ": expected a number, got '" + token + "'");
    }
  if (in >> token) throw std::runtime_error(path.string() + ": more than " + std::to_string(rows * cols) + " numbers");
  return matrix;
}

bool is_finite(const Eigen::Matrix4d& matrix) { return matrix.allFinite(); }

Eigen::Isometry3d to_isometry(const Eigen::Matrix4d& matrix, const std::string& where) {
  if (!matrix.allFinite()) throw std::runtime_error(where + ": pose has non-finite entries");
  const Eigen::Matrix3d rotation = matrix.topLeftCorner<3, 3>();
  const double orthonormality = (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).norm();
  if (orthonormality > 1e-3 || rotation.determinant() < 0 ||
      !matrix.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1), 1e-6))
    throw std::runtime_error(where + ": pose is not a rigid transform");
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  // Re-orthonormalise: files store 6-8 digits, and later products should not drift.
  pose.linear() = Eigen::Quaterniond(rotation).normalized().toRotationMatrix();
  pose.translation() = matrix.topRightCorner<3, 1>();
  return pose;
}

std::vector<std::pair<long long, fs::path>> numbered_files(const fs::path& folder, const std::string& prefix,
                                                         const std::string& suffix) {
  std::vector<std::pair<long long, fs::path>> files;
  if (!fs::is_directory(folder)) return files;
  for (const auto& entry : fs::directory_iterator(folder)) {
    if (!entry.is_regular_file()) continue;
    const std::string name = entry.path().filename().string();
    if (name.size() <= prefix.size() + suffix.size() || name.compare(0, prefix.size(), prefix) != 0 ||
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
      continue;
    const std::string middle = name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
    if (middle.find_first_not_of("0123456789") != std::string::npos) continue;
    files.emplace_back(std::stoll(middle), entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace slaim::io::detail
