#pragma once
// PNG output for every image the project writes (views, plots, synthetic frames).
#include <filesystem>
#include <opencv2/core.hpp>

namespace slaim::io {

// Encodes `image` (8-bit 1/3 channels in BGR order, or 16-bit single channel) and writes it
// atomically; throws std::runtime_error naming the file when encoding fails.
void write_png_atomically(const std::filesystem::path& path, const cv::Mat& image);

}  // namespace slaim::io
