#pragma once
// A top-down picture of a trajectory: the estimate (aligned onto the ground truth when there is
// one) and the ground truth as polylines in the plane of the two world axes along which the
// positions spread most, at one scale for both axes, with metric ticks, a legend, the keyframes
// and the start marked.
#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "slaim/eval/alignment.hpp"

namespace slaim::eval {

struct TrajectoryPlotOptions {
  int width = 900, height = 800;        // pixels of the whole picture
  std::vector<size_t> keyframes;        // indices into the estimate to mark
  std::string title = "trajectory (top-down)";
  AlignmentKind alignment = AlignmentKind::se3;
  double max_time_difference = 0.02;    // seconds, for pairing estimate and ground truth
  // Colours as 8-bit blue, green, red.
  std::array<int, 3> estimate_colour{{200, 90, 0}}, ground_truth_colour{{40, 40, 40}}, keyframe_colour{{0, 140, 255}},
      start_colour{{40, 170, 40}};
};

// Where world positions land in the picture.
struct TrajectoryPlotLayout {
  std::array<int, 2> axes{{0, 1}};       // world axes drawn horizontally (rightwards) and vertically (upwards)
  Eigen::Vector2d origin_world{0, 0};    // the plane coordinates drawn at origin_pixel
  Eigen::Vector2d origin_pixel{0, 0};
  double pixels_per_metre = 1;           // the same for both axes
  std::array<int, 4> plot_area{{0, 0, 0, 0}};  // x, y, width, height of the data area in pixels
  bool aligned = false;                  // the estimate was aligned onto the ground truth
  Similarity alignment;                  // estimate -> ground truth when aligned

  // Pixel (column, row) of a world point.
  Eigen::Vector2d to_pixel(const Eigen::Vector3d& world) const;
};

// The plot as an 8-bit BGR image of options.width x options.height pixels, and where it put the
// world. Throws std::invalid_argument as plot_trajectory_top_down does.
struct TrajectoryPicture {
  cv::Mat image;
  TrajectoryPlotLayout layout;
};
TrajectoryPicture draw_trajectory_top_down(const Trajectory& estimate, const std::optional<Trajectory>& ground_truth,
                                           const TrajectoryPlotOptions& options = {});

// Draws the plot and writes it to `png_path` atomically. Without enough poses matched in time
// the estimate is drawn as it is (the legend says so). Throws std::invalid_argument for an empty
// estimate or a picture too small to hold the axes, std::runtime_error when writing fails.
TrajectoryPlotLayout plot_trajectory_top_down(const Trajectory& estimate, const std::optional<Trajectory>& ground_truth,
                                              const std::filesystem::path& png_path,
                                              const TrajectoryPlotOptions& options = {});

}  // namespace slaim::eval
