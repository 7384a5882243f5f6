#pragma once
// The data a frame carries through the system. Plain containers only, so the core can use
// frames without OpenCV; loaders in slaim::io fill them.
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace slaim {

// Pinhole camera after undistortion (loaders undistort once, so rays stay pinhole).
struct Intrinsics {
  uint32_t width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

// Radial-tangential (OpenCV order k1 k2 p1 p2 k3) distortion of the raw images.
struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  bool any() const { return k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0 || k3 != 0; }
};

struct Frame {
  uint32_t index = 0;       // position in the (strided, limited) sequence
  double timestamp = 0.0;   // seconds, the colour image's
  Intrinsics intrinsics;
  std::vector<uint8_t> rgb;  // width * height * 3, row-major, RGB order
  std::vector<float> depth;  // width * height metres; 0 where invalid
  std::optional<Eigen::Isometry3d> ground_truth;  // camera-to-world
  std::string rgb_path, depth_path;  // for messages
  // Seconds from the colour image's capture to the depth image's, for sensors whose streams run
  // unsynchronised (TUM RGB-D); 0 where they are captured together.
  double depth_time_offset = 0.0;
};

}  // namespace slaim
