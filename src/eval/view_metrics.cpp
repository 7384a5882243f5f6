#include "slaim/eval/view_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace slaim::eval {

void DepthErrorSums::add(std::span<const float> reference, std::span<const float> rendered) {
  if (reference.size() != rendered.size())
    throw std::invalid_argument("depth error: " + std::to_string(rendered.size()) + " rendered depths for " +
                                std::to_string(reference.size()) + " reference pixels");
  for (size_t i = 0; i < reference.size(); ++i) {
    if (!(reference[i] > 0)) continue;
    const bool has_depth = rendered[i] > 0;
    const double error = std::abs((has_depth ? static_cast<double>(rendered[i]) : 0.0) - reference[i]);
    all += error;
    ++reference_pixels;
    if (has_depth) {
      covered += error;
      ++covered_pixels;
    }
  }
}

std::optional<ViewErrors> view_errors(std::span<const uint8_t> input_rgb, std::span<const float> input_depth,
                                      std::span<const float> rendered_rgb, std::span<const float> rendered_depth) {
  const size_t n = input_depth.size();
  if (input_rgb.size() != 3 * n || rendered_rgb.size() != 3 * n || rendered_depth.size() != n)
    throw std::invalid_argument("view errors: the images differ in size (" + std::to_string(n) + " input depths, " +
                                std::to_string(input_rgb.size()) + " input colours, " +
                                std::to_string(rendered_rgb.size()) + " rendered colours, " +
                                std::to_string(rendered_depth.size()) + " rendered depths)");
  DepthErrorSums depth;
  depth.add(input_depth, rendered_depth);
  if (depth.reference_pixels == 0) return std::nullopt;
  double squared = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!(input_depth[i] > 0)) continue;
    for (size_t c = 0; c < 3; ++c) {
      const double difference = rendered_rgb[3 * i + c] - input_rgb[3 * i + c] / 255.0;
      squared += difference * difference;
    }
  }
  ViewErrors errors;
  errors.pixels = depth.reference_pixels;
  const double mse = squared / (3.0 * static_cast<double>(depth.reference_pixels));
  errors.colour_psnr_db = -10.0 * std::log10(std::max(mse, 1e-10));
  if (depth.covered_pixels > 0) errors.depth_l1_m = depth.covered / static_cast<double>(depth.covered_pixels);
  errors.depth_missing_fraction =
      static_cast<double>(depth.reference_pixels - depth.covered_pixels) / static_cast<double>(depth.reference_pixels);
  return errors;
}

}  // namespace slaim::eval
