#include "slaim/slam/se3.hpp"

namespace slaim::slam {

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& omega) {
  const double angle = omega.norm();
  if (angle < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
}

Eigen::Isometry3d apply_offset(const Eigen::Isometry3d& base, const PoseOffset& offset) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = exp_so3(Eigen::Vector3d(offset[0], offset[1], offset[2])) * base.linear();
  pose.translation() = base.translation() + Eigen::Vector3d(offset[3], offset[4], offset[5]);
  return orthonormalised(pose);
}

Eigen::Isometry3d constant_velocity(const Eigen::Isometry3d& previous, const Eigen::Isometry3d& before_previous) {
  return orthonormalised(previous * before_previous.inverse() * previous);
}

Eigen::Isometry3d orthonormalised(const Eigen::Isometry3d& pose) {
  Eigen::Isometry3d result = pose;
  result.linear() = Eigen::Quaterniond(pose.linear()).normalized().toRotationMatrix();
  return result;
}

}  // namespace slaim::slam
