#include "picture.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace slaim::viewer {

PictureLayout PictureLayout::for_input(const Intrinsics& input, int panel_height) {
  if (input.width == 0 || input.height == 0) throw std::invalid_argument("the input frames have no pixels");
  PictureLayout layout;
  layout.panel_height = panel_height;
  layout.panel_width = std::max(1, int(std::lround(double(panel_height) * input.width / input.height)));
  layout.trajectory_width = std::max(480, 2 * layout.panel_width);
  return layout;
}

cv::Mat compose_picture(const PictureLayout& layout, const Frame& input, const loss::ImageLevel& view,
                        const cv::Mat& trajectory) {
  if (trajectory.type() != CV_8UC3 || trajectory.cols != layout.trajectory_width || trajectory.rows != layout.panel_height)
    throw std::logic_error("the trajectory panel does not fit the picture's layout");
  const cv::Size panel(layout.panel_width, layout.panel_height);
  cv::Mat picture(layout.height(), layout.width(), CV_8UC3);
  const cv::Mat input_rgb(int(input.intrinsics.height), int(input.intrinsics.width), CV_8UC3,
                          const_cast<uint8_t*>(input.rgb.data()));
  cv::Mat view_rgb;
  cv::Mat(int(view.height), int(view.width), CV_32FC3, const_cast<float*>(view.rgb.data())).convertTo(view_rgb, CV_8UC3, 255.0);
  cv::Mat input_panel = picture(cv::Rect(0, 0, panel.width, panel.height));
  cv::Mat view_panel = picture(cv::Rect(panel.width, 0, panel.width, panel.height));
  cv::Mat scaled;
  cv::resize(input_rgb, scaled, panel, 0, 0, cv::INTER_NEAREST);
  cv::cvtColor(scaled, input_panel, cv::COLOR_RGB2BGR);
  cv::resize(view_rgb, scaled, panel, 0, 0, cv::INTER_NEAREST);
  cv::cvtColor(scaled, view_panel, cv::COLOR_RGB2BGR);
  trajectory.copyTo(picture(cv::Rect(2 * panel.width, 0, layout.trajectory_width, panel.height)));
  return picture;
}

}  // namespace slaim::viewer
