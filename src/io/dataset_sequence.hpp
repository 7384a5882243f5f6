#pragma once
// What the dataset loaders share: each format lists its frames as file pairs with timestamps
// and poses, and one sequence class decodes, undistorts and crops them.
#include <Eigen/Core>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "slaim/io/dataset.hpp"

namespace slaim::io::detail {

struct FrameRecord {
  std::filesystem::path rgb, depth;
  double timestamp = 0.0;
  double depth_time_offset = 0.0;  // Frame::depth_time_offset
  std::optional<Eigen::Isometry3d> pose;
};

struct SequenceDescription {
  std::string name;
  std::filesystem::path root;
  // Camera of the raw depth images; colour is resized to it when resize_colour_to_depth.
  // A width and height of 0 are taken from the first depth image.
  Intrinsics intrinsics;
  Distortion distortion;
  double depth_scale = 1.0;  // raw units per metre
  bool resize_colour_to_depth = false;
  std::vector<FrameRecord> frames;  // every frame of the dataset, in order
  std::vector<std::string> warnings;
};

// Selects, checks and wraps the frames; throws naming the first missing or corrupt file.
std::unique_ptr<Dataset> make_sequence_dataset(SequenceDescription description, const DatasetOptions& options);

SequenceDescription describe_tum(const DatasetOptions& options);
SequenceDescription describe_replica(const DatasetOptions& options);
SequenceDescription describe_scannet(const DatasetOptions& options);
SequenceDescription describe_folder(const DatasetOptions& options);

// One line of a TUM list (rgb.txt, depth.txt): a timestamp and an image path, relative to the
// list's folder in the file and joined to it here.
struct ListedFile {
  double timestamp;
  std::filesystem::path path;
};
// The entries of a TUM list sorted by timestamp; throws naming the file and line of a bad one,
// or the file when it lists nothing.
std::vector<ListedFile> read_tum_file_list(const std::filesystem::path& list);

// For each colour entry, the depth entry paired with it, or none when no depth is within
// `tolerance` seconds: the depth nearest to the colour time shifted by the streams' local
// offset (the median offset of the nearest depths over the colour frames around it), so that
// consecutive colour frames keep one phase and never share a depth image while their streams
// keep one rate; where that depth is beyond the tolerance, the nearest one.
std::vector<std::optional<size_t>> pair_colour_with_depth(const std::vector<ListedFile>& colour,
                                                          const std::vector<ListedFile>& depth, double tolerance);

// camera.yaml of a folder dataset (README, Datasets).
struct FolderCamera {
  Intrinsics intrinsics;
  Distortion distortion;
  double depth_scale = 0;
  double fps = 30.0;
  bool timestamps_from_names = false;
};
// Throws naming the file and the key that is missing, unknown or out of range.
FolderCamera read_folder_camera(const std::filesystem::path& file);

struct ImageSize {
  int width = 0, height = 0;
};
// Throws unless `path` is a non-empty PNG or JPEG file whose header gives its size and whose
// end marker is present, which catches missing, truncated and wrongly sized images without
// decoding them. Damaged image data between the two is found only when the frame is decoded.
ImageSize check_image_file(const std::filesystem::path& path);

// Reads `rows` x `cols` whitespace-separated numbers from a text file.
Eigen::MatrixXd read_matrix_file(const std::filesystem::path& path, int rows, int cols);
// Throws unless `matrix` is a finite rigid transform (orthonormal rotation, last row 0 0 0 1).
Eigen::Isometry3d to_isometry(const Eigen::Matrix4d& matrix, const std::string& where);
bool is_finite(const Eigen::Matrix4d& matrix);

// Regular files in `folder` whose names start with `prefix` and end with `suffix`, ordered by
// the number between them; files whose middle is not a number are ignored.
std::vector<std::pair<long long, std::filesystem::path>> numbered_files(const std::filesystem::path& folder,
                                                                      const std::string& prefix,
                                                                      const std::string& suffix);

}  // namespace slaim::io::detail
