#pragma once
// The viewer's picture of one frame, side by side: the input colour, the map rendered from the
// tracked pose, and the trajectory so far (top-down, estimate and ground truth).
#include <opencv2/core.hpp>

#include "slaim/frame.hpp"
#include "slaim/loss/pyramid.hpp"

namespace slaim::viewer {

struct PictureLayout {
  int panel_width = 0, panel_height = 0;  // the input panel and the map panel, each
  int trajectory_width = 0;               // the trajectory panel, panel_height high

  // Panels panel_height pixels high, the image panels at the input's aspect ratio and the
  // trajectory panel twice as wide (at least 480 pixels, room for its axes and legend).
  static PictureLayout for_input(const Intrinsics& input, int panel_height);
  int width() const { return 2 * panel_width + trajectory_width; }
  int height() const { return panel_height; }
};

// 8-bit BGR, layout.width() x layout.height(): `input` and `view` (colour in [0, 1], any size)
// scaled to their panels with nearest-neighbour (pixels stay visible as pixels), then
// `trajectory` (8-bit BGR, trajectory_width x panel_height).
cv::Mat compose_picture(const PictureLayout& layout, const Frame& input, const loss::ImageLevel& view,
                        const cv::Mat& trajectory);

}  // namespace slaim::viewer
