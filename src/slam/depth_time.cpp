#include "slaim/slam/depth_time.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace slaim::slam {

Eigen::Isometry3d fraction_of_step(const Eigen::Isometry3d& step, double fraction) {
  const Eigen::AngleAxisd rotation(Eigen::Quaterniond(step.linear()).normalized());
  Eigen::Isometry3d result = Eigen::Isometry3d::Identity();
  result.linear() = Eigen::AngleAxisd(rotation.angle() * fraction, rotation.axis()).toRotationMatrix();
  result.translation() = fraction * step.translation();
  return result;
}

std::vector<float> depth_seen_from(const std::vector<float>& depth, const Intrinsics& k,
                                   const Eigen::Isometry3d& target_from_source) {
  const int width = static_cast<int>(k.width), height = static_cast<int>(k.height);
  constexpr float kNone = std::numeric_limits<float>::infinity();
  std::vector<float> nearest(depth.size(), kNone);
  const Eigen::Matrix3d rotation = target_from_source.linear();
  const Eigen::Vector3d translation = target_from_source.translation();
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const double z = depth[size_t(v) * width + u];
      if (!(z > 0)) continue;
      const Eigen::Vector3d source((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
      const Eigen::Vector3d target = rotation * source + translation;
      if (!(target.z() > 0)) continue;
      const long tu = std::lround(k.fx * target.x() / target.z() + k.cx);
      const long tv = std::lround(k.fy * target.y() / target.z() + k.cy);
      if (tu < 0 || tv < 0 || tu >= width || tv >= height) continue;
      float& kept = nearest[size_t(tv) * width + tu];
      kept = std::min(kept, static_cast<float>(target.z()));
    }
  }
  // Cracks: left and right first, then above and below, which also closes the pixels where a
  // crack column meets a crack row. A pixel whose own source pixel had no depth stays a hole:
  // over a fraction of a frame's motion the two are the same part of the scene.
  auto fill = [&](std::vector<float>& image, int step_u, int step_v) {
    const std::vector<float> before = image;
    for (int v = step_v; v + step_v < height; ++v) {
      for (int u = step_u; u + step_u < width; ++u) {
        const size_t i = size_t(v) * width + u, step = size_t(step_v) * width + step_u;
        if (before[i] != kNone || !(depth[i] > 0)) continue;
        if (before[i - step] != kNone && before[i + step] != kNone) image[i] = std::min(before[i - step], before[i + step]);
      }
    }
  };
  fill(nearest, 1, 0);
  fill(nearest, 0, 1);
  std::vector<float> seen(depth.size(), 0.0f);
  for (size_t i = 0; i < seen.size(); ++i)
    if (nearest[i] != kNone) seen[i] = nearest[i];
  return seen;
}

std::vector<float> depth_at_colour_time(const Frame& frame, const Eigen::Isometry3d& earlier, double earlier_time,
                                        const Eigen::Isometry3d& later, double later_time) {
  if (frame.depth_time_offset == 0 || !(later_time > earlier_time)) return frame.depth;
  // The motion in the camera's own frame: the pose at the colour time times its fraction over
  // the offset is the pose at the depth's time.
  const Eigen::Isometry3d motion = earlier.inverse() * later;
  const Eigen::Isometry3d colour_from_depth =
      fraction_of_step(motion, frame.depth_time_offset / (later_time - earlier_time));
  return depth_seen_from(frame.depth, frame.intrinsics, colour_from_depth);
}

}  // namespace slaim::slam
