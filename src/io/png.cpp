#include "slaim/io/png.hpp"

#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "slaim/io/file.hpp"

namespace slaim::io {

void write_png_atomically(const std::filesystem::path& path, const cv::Mat& image) {
  std::vector<uchar> bytes;
  if (image.empty() || !cv::imencode(".png", image, bytes)) throw std::runtime_error(path.string() + ": PNG encoding failed");
  write_file_atomically(path, std::string(bytes.begin(), bytes.end()));
}

}  // namespace slaim::io
