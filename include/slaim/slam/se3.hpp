#pragma once
// Rigid-motion helpers for camera-to-world poses and the renderer's 6-vector pose offsets
// (omega, tau): R = Exp(omega) R0, t = t0 + tau.
#include <Eigen/Geometry>
#include <array>

namespace slaim::slam {

using PoseOffset = std::array<double, 6>;  // omega (rad), tau (m)

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& omega);
// The pose the renderer uses for `base` moved by `offset`.
Eigen::Isometry3d apply_offset(const Eigen::Isometry3d& base, const PoseOffset& offset);
// P_t = P_{t-1} P_{t-2}^{-1} P_{t-1}: the last relative motion applied once more.
Eigen::Isometry3d constant_velocity(const Eigen::Isometry3d& previous, const Eigen::Isometry3d& before_previous);
// Rotation orthonormalised after float round trips and long chains of products.
Eigen::Isometry3d orthonormalised(const Eigen::Isometry3d& pose);

}  // namespace slaim::slam
