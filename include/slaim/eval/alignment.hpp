#pragma once
// Pairing two trajectories by time and aligning one onto the other, the first steps of every
// trajectory metric (TUM RGB-D benchmark tools: associate.py, evaluate_ate.py).
#include <Eigen/Geometry>
#include <utility>
#include <vector>

#include "slaim/io/trajectory.hpp"

namespace slaim::eval {

using io::StampedPose;
using io::Trajectory;

// Index pairs (into `first`, into `second`) matched one to one by timestamp: among all pairs
// closer than `max_difference` seconds, the closest are taken first. Sorted by first's time.
std::vector<std::pair<size_t, size_t>> associate_by_timestamp(const Trajectory& first, const Trajectory& second,
                                                             double max_difference);

// x -> scale * rotation * x + translation.
struct Similarity {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double scale = 1.0;

  Eigen::Vector3d apply(const Eigen::Vector3d& point) const { return scale * (rotation * point) + translation; }
  // Moves a camera-to-world pose: its position as a point, its orientation by the rotation.
  Eigen::Isometry3d apply(const Eigen::Isometry3d& pose) const;
  Eigen::Matrix4d matrix() const;
};

enum class AlignmentKind { se3, sim3 };

// The transform (rigid, or rigid plus scale for sim3) minimising the squared distances from
// the transformed `source` points to the `target` points (Umeyama 1991). Needs at least 3
// points that are not all on one line; throws otherwise.
Similarity align_points(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, AlignmentKind kind);

}  // namespace slaim::eval
