#pragma once
// How well a rendered view reproduces an input frame, over the pixels with valid input depth
// (the pixels the map was trained on), as the neural-SLAM papers report rendering quality.
#include <cstdint>
#include <optional>
#include <span>

namespace slaim::eval {

// Absolute depth errors over the pixels where the reference has depth (> 0), as sums, so that
// several views pool into one mean.
struct DepthErrorSums {
  double all = 0;       // |rendered - reference|, a pixel without rendered depth counting as depth 0
  double covered = 0;   // the same, over the pixels the rendering has depth at
  size_t reference_pixels = 0, covered_pixels = 0;

  // One view's depths (metres, 0 invalid), both row-major of the same size.
  void add(std::span<const float> reference, std::span<const float> rendered);
};

struct ViewErrors {
  size_t pixels = 0;  // with valid input depth
  // 10 log10(1 / MSE), colour in [0, 1], MSE over the pixels and 3 channels; an MSE below
  // 1e-10 counts as 1e-10 (100 dB), so that an exact match stays a finite number.
  double colour_psnr_db = 0;
  // Mean absolute depth error over the pixels the rendering has depth at; none when it has none.
  std::optional<double> depth_l1_m;
  double depth_missing_fraction = 0;  // share of the pixels without rendered depth
};

// The errors of a rendered view (colour 3 per pixel in [0, 1], depth in metres, 0 where it has
// no surface) against the input frame (colour 0..255, depth 0 where invalid). None when the
// input has no valid depth. Throws std::invalid_argument when the sizes disagree.
std::optional<ViewErrors> view_errors(std::span<const uint8_t> input_rgb, std::span<const float> input_depth,
                                      std::span<const float> rendered_rgb, std::span<const float> rendered_depth);

}  // namespace slaim::eval
