#include <gtest/gtest.h>

#include <cmath>

#include "slaim/slam/depth_time.hpp"

namespace slaim::slam {
namespace {

Intrinsics camera() {
  Intrinsics k;
  k.width = 64;
  k.height = 48;
  k.fx = k.fy = 50.0;
  k.cx = 31.5;
  k.cy = 23.5;
  return k;
}

std::vector<float> plane(const Intrinsics& k, float z) { return std::vector<float>(size_t(k.width) * k.height, z); }

TEST(FractionOfStep, ScalesTheAngleAndTheTranslation) {
  Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
  step.linear() = Eigen::AngleAxisd(0.03, Eigen::Vector3d(1, 2, 2).normalized()).toRotationMatrix();
  step.translation() = Eigen::Vector3d(0.012, -0.004, 0.002);
  EXPECT_TRUE(fraction_of_step(step, 1.0).isApprox(step, 1e-12));
  EXPECT_TRUE(fraction_of_step(step, 0.0).isApprox(Eigen::Isometry3d::Identity(), 1e-12));
  const Eigen::Isometry3d back = fraction_of_step(step, -0.4);
  EXPECT_NEAR(Eigen::AngleAxisd(back.linear()).angle(), 0.4 * 0.03, 1e-12);
  EXPECT_TRUE(back.linear().isApprox(fraction_of_step(step, 0.4).linear().transpose(), 1e-12));
  EXPECT_TRUE(back.translation().isApprox(-0.4 * step.translation(), 1e-12));
}

TEST(DepthSeenFrom, TheSameCameraSeesTheSameDepth) {
  const Intrinsics k = camera();
  std::vector<float> depth = plane(k, 1.5f);
  depth[100] = 0.0f;
  depth[200] = 0.8f;
  EXPECT_EQ(depth_seen_from(depth, k, Eigen::Isometry3d::Identity()), depth);
}

TEST(DepthSeenFrom, ASidewaysMoveShiftsThePixelsAndLeavesTheUncoveredEdgeInvalid) {
  const Intrinsics k = camera();
  std::vector<float> depth = plane(k, 2.0f);
  depth[size_t(10) * k.width + 20] = 1.0f;  // a nearer point, 2 pixels of parallax more
  // The target camera 8 cm to the right (+x): a point at 2 m moves 2 pixels left, at 1 m 4.
  Eigen::Isometry3d target_from_source = Eigen::Isometry3d::Identity();
  target_from_source.translation() = Eigen::Vector3d(-0.08, 0, 0);
  const std::vector<float> seen = depth_seen_from(depth, k, target_from_source);
  for (uint32_t v = 0; v < k.height; ++v) {
    for (uint32_t u = 0; u < k.width; ++u) {
      const float value = seen[size_t(v) * k.width + u];
      if (u >= k.width - 2)
        EXPECT_EQ(value, 0.0f) << u << "," << v;
      else if (v == 10 && u == 16)
        EXPECT_FLOAT_EQ(value, 1.0f);
      else
        EXPECT_FLOAT_EQ(value, 2.0f) << u << "," << v;  // (18, 10), whose point moved off, as a crack
    }
  }
}

TEST(DepthSeenFrom, TheNearerOfTwoPointsIsKeptAndMovingCloserFillsTheCracks) {
  const Intrinsics k = camera();
  // Moving 5 cm towards a plane at 1 m enlarges it by 5 %: some target pixels fall between
  // projected points, and take their neighbours' depth.
  Eigen::Isometry3d target_from_source = Eigen::Isometry3d::Identity();
  target_from_source.translation() = Eigen::Vector3d(0, 0, -0.05);
  const std::vector<float> seen = depth_seen_from(plane(k, 1.0f), k, target_from_source);
  for (float value : seen) EXPECT_FLOAT_EQ(value, 0.95f);
  // Moving away shrinks it: the border loses its points, and nearer points win collisions.
  target_from_source.translation() = Eigen::Vector3d(0, 0, 0.05);
  std::vector<float> depth = plane(k, 1.0f);
  for (uint32_t u = 0; u < k.width; ++u) depth[size_t(24) * k.width + u] = 0.5f;  // a nearer row
  const std::vector<float> away = depth_seen_from(depth, k, target_from_source);
  EXPECT_EQ(away[0], 0.0f);
  EXPECT_FLOAT_EQ(away[size_t(24) * k.width + 32], 0.55f);
  EXPECT_FLOAT_EQ(away[size_t(12) * k.width + 32], 1.05f);
}

}  // namespace
}  // namespace slaim::slam
