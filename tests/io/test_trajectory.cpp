#include <gtest/gtest.h>

#include <fstream>

#include "slaim/io/trajectory.hpp"

namespace slaim::io {
namespace {

TEST(Trajectory, RoundTripsThroughTumFormat) {
  Trajectory original;
  for (int i = 0; i < 5; ++i) {
    StampedPose pose;
    pose.timestamp = 1305031102.175304 + 0.033 * i;
    pose.camera_to_world = Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d(1, 2, 3).normalized());
    pose.camera_to_world.translation() = Eigen::Vector3d(0.1 * i, -0.2, 1.5 + i);
    original.push_back(pose);
  }
  auto path = std::filesystem::temp_directory_path() / "slaim_trajectory_roundtrip.txt";
  write_tum_trajectory(path, original);
  Trajectory loaded = read_tum_trajectory(path);
  ASSERT_EQ(loaded.size(), original.size());
  for (size_t i = 0; i < loaded.size(); ++i) {
    EXPECT_NEAR(loaded[i].timestamp, original[i].timestamp, 1e-6);
    EXPECT_TRUE(loaded[i].camera_to_world.isApprox(original[i].camera_to_world, 1e-8));
  }
  EXPECT_FALSE(std::filesystem::exists(path.string() + ".tmp"));
}

TEST(Trajectory, RejectsMalformedLinesWithTheirNumber) {
  auto path = std::filesystem::temp_directory_path() / "slaim_trajectory_bad.txt";
  std::ofstream(path) << "# header\n1.0 0 0 0 0 0 0 1\n2.0 0 0 zero\n";
  try {
    read_tum_trajectory(path);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(":3:"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_tum_trajectory("/nonexistent/trajectory.txt"), std::runtime_error);
}

}  // namespace
}  // namespace slaim::io
