#pragma once
// RGB-D sequences behind one interface: TUM RGB-D, Replica (as NICE-SLAM ships it), ScanNet,
// a plain folder for a user's own camera, and the built-in synthetic room. Every loader checks
// its files when it opens, so a missing, truncated or wrongly sized image stops the run before
// it starts; frames decode on demand.
//
// Conventions shared by every loader: colour is 8-bit RGB, depth is in metres (0 = invalid),
// images are undistorted once (Frame::intrinsics is a pinhole camera), poses are
// camera-to-world with the OpenCV camera axes (x right, y down, z forward).
#include <filesystem>
#include <future>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "slaim/frame.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/io/trajectory.hpp"
#include "slaim/mesh.hpp"

namespace slaim::io {

class ConfigReader;

enum class DatasetType { tum, replica, scannet, folder, synthetic };
std::string_view dataset_type_name(DatasetType type);

struct DatasetOptions {
  DatasetType type = DatasetType::tum;
  std::filesystem::path path;
  // The sequence is frames first_frame, first_frame + stride, ... of the dataset, at most
  // max_frames of them (0: all).
  uint32_t first_frame = 0;
  uint32_t stride = 1;
  uint32_t max_frames = 0;
  // Pixels removed from every side after undistortion (dark or invalid borders).
  uint32_t crop = 0;
  // Raw depth units per metre, replacing the dataset's own (TUM 5000, Replica 6553.5,
  // ScanNet 1000, folder: its intrinsics file).
  std::optional<double> depth_scale;
  // Seconds: the largest gap between a colour frame and the depth map or ground-truth pose
  // paired with it.
  double association_tolerance = 0.02;
  // TUM camera ("fr1", "fr2", "fr3"); empty: taken from the folder name (...freiburg1...).
  std::string camera;
  // The synthetic room (type synthetic), read from the top-level "synthetic" keys; max_frames
  // caps its frame count.
  SyntheticSceneOptions synthetic;

  // Reads the keys under `prefix` ("dataset.type", "dataset.path", ...) and "synthetic.*".
  void read(ConfigReader& reader, const std::string& prefix = "dataset");
};

class Dataset {
 public:
  virtual ~Dataset() = default;
  // Frames of the selected (strided, limited) sequence.
  virtual size_t size() const = 0;
  // Decodes frame i; throws naming the file when an image cannot be read.
  virtual Frame frame(size_t i) const = 0;
  // The camera of the frames the dataset returns: after undistortion and cropping.
  virtual Intrinsics intrinsics() const = 0;
  // The distortion of the raw images, which the loader removes.
  virtual Distortion distortion() const = 0;
  // Ground-truth camera-to-world poses of the selected frames, stamped with their
  // timestamps; nullopt when the dataset has none.
  virtual std::optional<Trajectory> ground_truth() const = 0;
  virtual std::string name() const = 0;
  // The scene's true surface, where the dataset has one (the synthetic room); nullopt otherwise.
  virtual std::optional<Mesh> ground_truth_mesh() const { return std::nullopt; }
  // Problems the loader worked around (skipped frames, say), already printed to stderr.
  virtual std::vector<std::string> warnings() const { return {}; }
};

// Opens the dataset the options describe; throws naming the first missing or corrupt file.
std::unique_ptr<Dataset> open_dataset(const DatasetOptions& options);

// A dataset's frames in order, each decoded on a thread of its own while the caller works on
// the one before, so that reading images from disk overlaps the device's work instead of
// adding to it. The dataset must outlive the reader and stay unused by others while it reads.
class FrameReader {
 public:
  explicit FrameReader(const Dataset& dataset);
  ~FrameReader();
  FrameReader(const FrameReader&) = delete;
  FrameReader& operator=(const FrameReader&) = delete;

  bool done() const { return next_ >= dataset_.size(); }
  // The next frame of the sequence, and the read of the one after it started. Throws the
  // loader's error (naming the file) for the frame that has it; the frames before it come first.
  Frame next();
  // Seconds next() has waited for a frame still being decoded, in all.
  double waited_seconds() const { return waited_seconds_; }

 private:
  void start_reading();

  const Dataset& dataset_;
  size_t next_ = 0;
  std::future<Frame> reading_;  // frame next_, when next_ < size()
  double waited_seconds_ = 0;
};

// Pose at `timestamp`, interpolated (linear translation, slerp rotation) between the two
// samples of a time-sorted trajectory around it; nullopt outside the trajectory or when those
// samples are more than `max_gap` seconds apart.
std::optional<Eigen::Isometry3d> interpolate_pose(const Trajectory& sorted, double timestamp, double max_gap);

// TUM camera parameters of the freiburg1/2/3 sensors (from the benchmark's page), for
// 640x480 images; `camera` is "fr1", "fr2" or "fr3".
struct TumCamera {
  Intrinsics intrinsics;
  Distortion distortion;
};
TumCamera tum_camera(std::string_view camera);

}  // namespace slaim::io
