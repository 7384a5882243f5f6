#include "slaim/eval/trajectory_plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "slaim/io/png.hpp"
#include "slaim/eval/ate.hpp"
#include "slaim/io/trajectory.hpp"

namespace slaim::eval {

namespace {

constexpr int kMarginLeft = 80, kMarginRight = 24, kMarginTop = 72, kMarginBottom = 56;
constexpr double kSmallestExtent = 0.05;  // metres shown at least, so a standing camera still gets a scale

cv::Scalar bgr(const std::array<int, 3>& c) { return cv::Scalar(c[0], c[1], c[2]); }

// 1, 2 or 5 times a power of ten, near `rough`.
double nice_step(double rough) {
  const double power = std::pow(10.0, std::floor(std::log10(rough)));
  const double mantissa = rough / power;
  return (mantissa < 1.5 ? 1.0 : mantissa < 3.5 ? 2.0 : mantissa < 7.5 ? 5.0 : 10.0) * power;
}

std::string tick_label(double value, double step) {
  const int decimals = std::max(0, -static_cast<int>(std::floor(std::log10(step) + 1e-9)));
  char text[32];
  std::snprintf(text, sizeof(text), "%.*f", decimals, std::abs(value) < step * 1e-6 ? 0.0 : value);
  return text;
}

void put_text(cv::Mat& image, const std::string& text, cv::Point at, double scale = 0.45, int thickness = 1) {
  cv::putText(image, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), thickness, cv::LINE_AA);
}

cv::Point pixel_of(const TrajectoryPlotLayout& layout, const Eigen::Vector3d& world) {
  const Eigen::Vector2d p = layout.to_pixel(world);
  return cv::Point(static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y())));
}

}  // namespace

Eigen::Vector2d TrajectoryPlotLayout::to_pixel(const Eigen::Vector3d& world) const {
  const Eigen::Vector2d plane(world[axes[0]], world[axes[1]]);
  const Eigen::Vector2d offset = (plane - origin_world) * pixels_per_metre;
  return Eigen::Vector2d(origin_pixel.x() + offset.x(), origin_pixel.y() - offset.y());
}

namespace {

// `what` names the picture in error messages ("trajectory plot 'out/trajectory.png'").
TrajectoryPicture draw(const Trajectory& estimate, const std::optional<Trajectory>& ground_truth,
                       const TrajectoryPlotOptions& options, const std::string& what) {
  if (estimate.empty()) throw std::invalid_argument(what + ": the estimate has no poses to draw");
  const int area_width = options.width - kMarginLeft - kMarginRight, area_height = options.height - kMarginTop - kMarginBottom;
  if (area_width < 100 || area_height < 100)
    throw std::invalid_argument(what + ": " + std::to_string(options.width) + "x" +
                                std::to_string(options.height) + " pixels leave no room for the axes (need at least " +
                                std::to_string(100 + kMarginLeft + kMarginRight) + "x" +
                                std::to_string(100 + kMarginTop + kMarginBottom) + ")");
  for (size_t k : options.keyframes)
    if (k >= estimate.size())
      throw std::invalid_argument(what + ": keyframe index " + std::to_string(k) +
                                  " is beyond the estimate's " + std::to_string(estimate.size()) + " poses");

  TrajectoryPlotLayout layout;
  const bool has_truth = ground_truth && !ground_truth->empty();
  std::string estimate_label = "estimate";
  if (has_truth) {
    try {
      AteOptions ate_options;
      ate_options.alignment = options.alignment;
      ate_options.max_time_difference = options.max_time_difference;
      const AteResult ate = absolute_trajectory_error(estimate, *ground_truth, ate_options);
      layout.aligned = true;
      layout.alignment = ate.alignment;
      char text[64];
      std::snprintf(text, sizeof(text), "estimate (aligned, ATE RMSE %.2f cm)", ate.translation.rmse * 100);
      estimate_label = text;
    } catch (const std::exception&) {
      estimate_label = "estimate (not aligned: too few poses match in time)";
    }
  }
  std::vector<Eigen::Vector3d> estimate_points, truth_points;
  for (const auto& pose : estimate)
    estimate_points.push_back(layout.aligned ? layout.alignment.apply(pose.camera_to_world.translation())
                                             : pose.camera_to_world.translation());
  if (has_truth)
    for (const auto& pose : *ground_truth) truth_points.push_back(pose.camera_to_world.translation());

  Eigen::AlignedBox3d bounds;
  for (const auto& p : estimate_points) bounds.extend(p);
  for (const auto& p : truth_points) bounds.extend(p);
  const Eigen::Vector3d extent = bounds.sizes();
  std::array<int, 3> order{{0, 1, 2}};
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return extent[a] > extent[b]; });
  layout.axes = {std::min(order[0], order[1]), std::max(order[0], order[1])};
  const int u = layout.axes[0], v = layout.axes[1];
  const double extent_u = std::max(extent[u], kSmallestExtent), extent_v = std::max(extent[v], kSmallestExtent);
  layout.pixels_per_metre = std::min(area_width / (1.1 * extent_u), area_height / (1.1 * extent_v));
  const Eigen::Vector3d centre = bounds.center();
  layout.origin_world = Eigen::Vector2d(centre[u], centre[v]);
  layout.origin_pixel = Eigen::Vector2d(kMarginLeft + area_width / 2.0, kMarginTop + area_height / 2.0);
  layout.plot_area = {kMarginLeft, kMarginTop, area_width, area_height};

  cv::Mat image(options.height, options.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Rect area(kMarginLeft, kMarginTop, area_width, area_height);

  // Grid and tick labels, one step for both axes so that squares stay squares.
  const double s = layout.pixels_per_metre;
  const double u_low = layout.origin_world.x() - (area_width / 2.0) / s, u_high = layout.origin_world.x() + (area_width / 2.0) / s;
  const double v_low = layout.origin_world.y() - (area_height / 2.0) / s, v_high = layout.origin_world.y() + (area_height / 2.0) / s;
  const double step = nice_step(std::max(u_high - u_low, v_high - v_low) / 8.0);
  const char* axis_names[3] = {"x", "y", "z"};
  for (double t = std::ceil(u_low / step) * step; t <= u_high; t += step) {
    const int x = static_cast<int>(std::lround(layout.origin_pixel.x() + (t - layout.origin_world.x()) * s));
    cv::line(image, {x, area.y}, {x, area.y + area.height - 1}, cv::Scalar(225, 225, 225), 1);
    cv::line(image, {x, area.y + area.height}, {x, area.y + area.height + 5}, cv::Scalar(0, 0, 0), 1);
    const std::string label = tick_label(t, step);
    int baseline = 0;
    const cv::Size size = cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, 0.4, 1, &baseline);
    put_text(image, label, {x - size.width / 2, area.y + area.height + 20}, 0.4);
  }
  for (double t = std::ceil(v_low / step) * step; t <= v_high; t += step) {
    const int y = static_cast<int>(std::lround(layout.origin_pixel.y() - (t - layout.origin_world.y()) * s));
    cv::line(image, {area.x, y}, {area.x + area.width - 1, y}, cv::Scalar(225, 225, 225), 1);
    cv::line(image, {area.x - 5, y}, {area.x, y}, cv::Scalar(0, 0, 0), 1);
    const std::string label = tick_label(t, step);
    int baseline = 0;
    const cv::Size size = cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, 0.4, 1, &baseline);
    put_text(image, label, {area.x - 8 - size.width, y + size.height / 2}, 0.4);
  }
  cv::rectangle(image, area, cv::Scalar(0, 0, 0), 1);
  put_text(image, std::string(axis_names[u]) + " [m]", {area.x + area.width / 2 - 15, options.height - 12}, 0.5);
  put_text(image, std::string(axis_names[v]) + " [m]", {8, area.y - 8}, 0.5);

  // Polylines without anti-aliasing, so each curve keeps exactly its legend colour.
  auto polyline = [&](const std::vector<Eigen::Vector3d>& points, const cv::Scalar& colour, int thickness) {
    std::vector<cv::Point> pixels;
    for (const auto& p : points) pixels.push_back(pixel_of(layout, p));
    if (pixels.size() == 1) pixels.push_back(pixels[0]);
    cv::polylines(image, pixels, false, colour, thickness, cv::LINE_8);
  };
  if (has_truth) polyline(truth_points, bgr(options.ground_truth_colour), 1);
  polyline(estimate_points, bgr(options.estimate_colour), 2);
  for (size_t k : options.keyframes) cv::circle(image, pixel_of(layout, estimate_points[k]), 5, bgr(options.keyframe_colour), 2);
  cv::circle(image, pixel_of(layout, estimate_points.front()), 6, bgr(options.start_colour), cv::FILLED);

  put_text(image, options.title, {kMarginLeft, 24}, 0.6);
  struct Entry {
    std::string label;
    cv::Scalar colour;
    int kind;  // 0 line, 1 ring, 2 dot
  };
  std::vector<Entry> legend;
  if (has_truth) legend.push_back({"ground truth", bgr(options.ground_truth_colour), 0});
  legend.push_back({estimate_label, bgr(options.estimate_colour), 0});
  if (!options.keyframes.empty()) legend.push_back({"keyframes", bgr(options.keyframe_colour), 1});
  legend.push_back({"start", bgr(options.start_colour), 2});
  int x = kMarginLeft;
  const int y = 50;
  for (const Entry& entry : legend) {
    if (entry.kind == 0) cv::line(image, {x, y - 4}, {x + 24, y - 4}, entry.colour, 2, cv::LINE_8);
    if (entry.kind == 1) cv::circle(image, {x + 12, y - 4}, 5, entry.colour, 2);
    if (entry.kind == 2) cv::circle(image, {x + 12, y - 4}, 6, entry.colour, cv::FILLED);
    put_text(image, entry.label, {x + 30, y});
    int baseline = 0;
    x += 30 + cv::getTextSize(entry.label, cv::FONT_HERSHEY_SIMPLEX, 0.45, 1, &baseline).width + 24;
  }

  return {image, layout};
}

}  // namespace

TrajectoryPicture draw_trajectory_top_down(const Trajectory& estimate, const std::optional<Trajectory>& ground_truth,
                                           const TrajectoryPlotOptions& options) {
  return draw(estimate, ground_truth, options, "trajectory plot");
}

TrajectoryPlotLayout plot_trajectory_top_down(const Trajectory& estimate, const std::optional<Trajectory>& ground_truth,
                                              const std::filesystem::path& png_path,
                                              const TrajectoryPlotOptions& options) {
  TrajectoryPicture picture = draw(estimate, ground_truth, options, "trajectory plot '" + png_path.string() + "'");
  io::write_png_atomically(png_path, picture.image);
  return picture.layout;
}

}  // namespace slaim::eval
