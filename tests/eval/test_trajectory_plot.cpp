// The top-down trajectory plot: a known circle must land where the layout says, at one scale
// for both axes, in the estimate's colour; a misplaced estimate is aligned onto the ground truth.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>

#include "slaim/eval/trajectory_plot.hpp"
#include "support/gpu_test.hpp"

namespace slaim::eval {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A circle of `radius` around `centre` in the x-z plane, with a small wobble in y.
Trajectory circle(const Eigen::Vector3d& centre, double radius, size_t poses) {
  Trajectory trajectory;
  for (size_t i = 0; i < poses; ++i) {
    const double a = 2 * kPi * double(i) / double(poses - 1);
    StampedPose pose;
    pose.timestamp = 0.1 * double(i);
    pose.camera_to_world.translation() = centre + Eigen::Vector3d(radius * std::cos(a), 0.01 * std::sin(5 * a), radius * std::sin(a));
    trajectory.push_back(pose);
  }
  return trajectory;
}

struct ColourPixels {
  std::vector<Eigen::Vector2d> pixels;
  Eigen::AlignedBox2d bounds;
};

// Pixels of exactly `colour` (blue, green, red) inside the plot area.
ColourPixels pixels_of(const cv::Mat& image, const std::array<int, 3>& colour, const std::array<int, 4>& area) {
  ColourPixels out;
  for (int y = area[1]; y < area[1] + area[3]; ++y)
    for (int x = area[0]; x < area[0] + area[2]; ++x) {
      const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
      if (p[0] == colour[0] && p[1] == colour[1] && p[2] == colour[2]) {
        out.pixels.emplace_back(x, y);
        out.bounds.extend(Eigen::Vector2d(x, y));
      }
    }
  return out;
}

TEST(TrajectoryPlot, CircleLandsOnItsProjectionAtOneScale) {
  const auto dir = slaim::test::scratch_directory("plot");
  const Eigen::Vector3d centre(0.5, 1.0, 0.2);
  const double radius = 1.0;
  const Trajectory estimate = circle(centre, radius, 200);
  TrajectoryPlotOptions options;
  options.width = 700;
  options.height = 500;  // not square: equal scale must still hold
  options.keyframes = {0, 50, 100, 150};
  const TrajectoryPlotLayout layout = plot_trajectory_top_down(estimate, std::nullopt, dir / "circle.png", options);

  EXPECT_EQ(layout.axes[0], 0);  // x and z spread, y barely moves
  EXPECT_EQ(layout.axes[1], 2);
  EXPECT_FALSE(layout.aligned);
  const cv::Mat image = cv::imread((dir / "circle.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, 700);
  EXPECT_EQ(image.rows, 500);

  const ColourPixels drawn = pixels_of(image, options.estimate_colour, layout.plot_area);
  ASSERT_GT(drawn.pixels.size(), 500u);
  // Where the layout puts the circle's centre and radius, computed from the layout's scale.
  const Eigen::Vector2d c = layout.to_pixel(centre);
  const double r = radius * layout.pixels_per_metre;
  EXPECT_GT(r, 150);  // the circle fills the shorter side
  for (const auto& p : drawn.pixels) ASSERT_NEAR((p - c).norm(), r, 3.0) << "pixel " << p.transpose();
  // One scale for both axes: the drawn circle is as wide as it is tall.
  const Eigen::Vector2d size = drawn.bounds.sizes();
  EXPECT_NEAR(size.x(), size.y(), 3.0);
  EXPECT_NEAR(size.x(), 2 * r, 4.0);
  // The start marker sits on the first pose.
  const Eigen::Vector2d start = layout.to_pixel(estimate.front().camera_to_world.translation());
  const cv::Vec3b s = image.at<cv::Vec3b>(int(std::lround(start.y())), int(std::lround(start.x())));
  EXPECT_EQ(s, cv::Vec3b(options.start_colour[0], options.start_colour[1], options.start_colour[2]));
  // Keyframe rings.
  EXPECT_FALSE(pixels_of(image, options.keyframe_colour, layout.plot_area).pixels.empty());
}

TEST(TrajectoryPlot, EstimateIsAlignedOntoTheGroundTruth) {
  const auto dir = slaim::test::scratch_directory("plot");
  const Eigen::Vector3d centre(0.0, 0.0, 1.0);
  const double radius = 0.8;
  const Trajectory truth = circle(centre, radius, 120);
  // The estimate in another frame: rotated and shifted by a metre.
  Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();
  offset.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitY()).toRotationMatrix();
  offset.translation() = Eigen::Vector3d(1.0, -0.5, 2.0);
  Trajectory estimate = truth;
  for (auto& pose : estimate) pose.camera_to_world = offset * pose.camera_to_world;

  TrajectoryPlotOptions options;
  const TrajectoryPlotLayout layout = plot_trajectory_top_down(estimate, truth, dir / "aligned.png", options);
  EXPECT_TRUE(layout.aligned);
  const cv::Mat image = cv::imread((dir / "aligned.png").string(), cv::IMREAD_COLOR);
  ASSERT_EQ(image.cols, options.width);
  ASSERT_EQ(image.rows, options.height);
  const ColourPixels drawn = pixels_of(image, options.estimate_colour, layout.plot_area);
  ASSERT_GT(drawn.pixels.size(), 500u);
  const Eigen::Vector2d c = layout.to_pixel(centre);
  const double r = radius * layout.pixels_per_metre;
  for (const auto& p : drawn.pixels) ASSERT_NEAR((p - c).norm(), r, 3.0) << "pixel " << p.transpose();
}

TEST(TrajectoryPlot, EmptyEstimateIsAClearError) {
  const auto dir = slaim::test::scratch_directory("plot");
  try {
    plot_trajectory_top_down({}, std::nullopt, dir / "empty.png");
    FAIL() << "an empty estimate must be refused";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("empty.png"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("no poses"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "empty.png"));
}

TEST(TrajectoryPlot, TooSmallPictureIsRefused) {
  const auto dir = slaim::test::scratch_directory("plot");
  TrajectoryPlotOptions options;
  options.width = 120;
  EXPECT_THROW(plot_trajectory_top_down(circle(Eigen::Vector3d::Zero(), 1, 10), std::nullopt, dir / "small.png", options),
               std::invalid_argument);
}

// The picture an application shows (the viewer's trajectory panel) is the one the file holds.
TEST(TrajectoryPlot, DrawnPictureIsTheWrittenFile) {
  const auto dir = slaim::test::scratch_directory("plot");
  const Trajectory estimate = circle(Eigen::Vector3d(0.1, 0.2, 0.3), 0.5, 40);
  const Trajectory truth = circle(Eigen::Vector3d(0.1, 0.2, 0.3), 0.55, 40);
  TrajectoryPlotOptions options;
  options.width = 400;
  options.height = 300;
  const TrajectoryPicture picture = draw_trajectory_top_down(estimate, truth, options);
  ASSERT_EQ(picture.image.type(), CV_8UC3);
  ASSERT_EQ(picture.image.cols, 400);
  ASSERT_EQ(picture.image.rows, 300);
  EXPECT_TRUE(picture.layout.aligned);
  const TrajectoryPlotLayout written = plot_trajectory_top_down(estimate, truth, dir / "plot.png", options);
  EXPECT_EQ(written.pixels_per_metre, picture.layout.pixels_per_metre);
  const cv::Mat file = cv::imread((dir / "plot.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(file.empty());
  EXPECT_EQ(cv::norm(file, picture.image, cv::NORM_INF), 0.0);
  EXPECT_GT(pixels_of(picture.image, options.estimate_colour, picture.layout.plot_area).pixels.size(), 50u);
}

}  // namespace
}  // namespace slaim::eval
