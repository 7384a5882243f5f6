// Checks slaim_viewer's pictures for tests/viewer/check_viewer.sh, exit status 1 naming what failed:
//   check_pictures frames DIR COUNT PANEL_WIDTH PANEL_HEIGHT MIN_PSNR_DB
//     DIR/frame_0000.png ... exist, each PANEL_HEIGHT high and wide enough for two panels and a
//     trajectory; the map panel is not blank: not uniform, its colour PSNR against the input
//     panel reaches MIN_PSNR_DB, and it is no copy of the input; the trajectory panel is drawn on.
//   check_pictures capture XWD PNG
//     the window's content, captured by `xwd` (ZPixmap, 24 or 32 bits per pixel), is the picture
//     PNG holds (size and pixels).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

double psnr_db(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat difference;
  cv::absdiff(a, b, difference);
  difference.convertTo(difference, CV_64F, 1.0 / 255.0);
  const cv::Scalar per_channel = cv::mean(difference.mul(difference));
  const double mse = (per_channel[0] + per_channel[1] + per_channel[2]) / 3.0;
  return 10.0 * std::log10(1.0 / std::max(mse, 1e-10));
}

cv::Mat read_png(const std::filesystem::path& path) {
  cv::Mat image = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (image.empty()) throw std::runtime_error(path.string() + ": missing or not an image");
  return image;
}

int check_frames(const std::filesystem::path& dir, int count, int panel_width, int panel_height, double min_psnr) {
  int failures = 0;
  for (int i = 0; i < count; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%04d.png", i);
    const cv::Mat picture = read_png(dir / name);
    if (picture.rows != panel_height || picture.cols < 2 * panel_width + 480) {
      std::printf("FAIL: %s is %dx%d, expected %d high and at least %d wide\n", name, picture.cols, picture.rows,
                  panel_height, 2 * panel_width + 480);
      ++failures;
      continue;
    }
    const cv::Mat input = picture(cv::Rect(0, 0, panel_width, panel_height));
    const cv::Mat map = picture(cv::Rect(panel_width, 0, panel_width, panel_height));
    const cv::Mat trajectory = picture(cv::Rect(2 * panel_width, 0, picture.cols - 2 * panel_width, panel_height));
    const double psnr = psnr_db(map, input);
    const double black = psnr_db(cv::Mat::zeros(input.size(), input.type()), input);
    cv::Scalar mean, deviation, map_mean, map_deviation;
    cv::meanStdDev(trajectory, mean, deviation);
    cv::meanStdDev(map, map_mean, map_deviation);
    const cv::Mat uniform(input.size(), input.type(), cv::mean(input));
    std::printf("%s: map panel %.2f dB against the input (a black panel: %.2f dB, one of the input's mean colour: %.2f "
                "dB), spread %.1f; trajectory panel spread %.1f\n",
                name, psnr, black, psnr_db(uniform, input), map_deviation[0], deviation[0]);
    if (map_deviation[0] < 2) {
      std::printf("FAIL: %s: the map panel is uniform\n", name);
      ++failures;
    }
    if (!(psnr >= min_psnr)) {
      std::printf("FAIL: %s: the map panel reaches %.2f dB against the input, below %.2f\n", name, psnr, min_psnr);
      ++failures;
    }
    if (cv::norm(map, input, cv::NORM_INF) == 0) {
      std::printf("FAIL: %s: the map panel is a copy of the input panel\n", name);
      ++failures;
    }
    if (deviation[0] < 5) {
      std::printf("FAIL: %s: the trajectory panel is blank\n", name);
      ++failures;
    }
  }
  return failures;
}

uint32_t big_endian(const std::vector<uint8_t>& bytes, size_t offset) {
  if (offset + 4 > bytes.size()) throw std::runtime_error("the capture ends inside its header");
  return uint32_t(bytes[offset]) << 24 | uint32_t(bytes[offset + 1]) << 16 | uint32_t(bytes[offset + 2]) << 8 |
         uint32_t(bytes[offset + 3]);
}

// An X window dump (X11's XWDFile.h: a header of big-endian 32-bit fields, the window name,
// the colour map, then the pixels row by row) as 8-bit BGR.
cv::Mat read_xwd(const std::filesystem::path& path) {
  std::ifstream file(path, std::ios::binary);
  const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  const uint32_t header_size = big_endian(bytes, 0), version = big_endian(bytes, 4), format = big_endian(bytes, 8);
  const uint32_t width = big_endian(bytes, 16), height = big_endian(bytes, 20), byte_order = big_endian(bytes, 28);
  const uint32_t bits_per_pixel = big_endian(bytes, 44), bytes_per_line = big_endian(bytes, 48);
  const uint32_t red_mask = big_endian(bytes, 56), green_mask = big_endian(bytes, 60), blue_mask = big_endian(bytes, 64);
  const uint32_t colours = big_endian(bytes, 76);
  if (version != 7 || format != 2 || (bits_per_pixel != 32 && bits_per_pixel != 24))
    throw std::runtime_error(path.string() + ": expected an XWD version 7 ZPixmap of 24 or 32 bits per pixel");
  const size_t pixels_at = size_t(header_size) + size_t(colours) * 12;
  if (pixels_at + size_t(bytes_per_line) * height > bytes.size()) throw std::runtime_error(path.string() + ": truncated");
  auto shift_of = [](uint32_t mask) {
    int shift = 0;
    while (mask && !(mask & 1u)) mask >>= 1, ++shift;
    return shift;
  };
  const int red_shift = shift_of(red_mask), green_shift = shift_of(green_mask), blue_shift = shift_of(blue_mask);
  const size_t step = bits_per_pixel / 8;
  cv::Mat image(int(height), int(width), CV_8UC3);
  for (uint32_t y = 0; y < height; ++y)
    for (uint32_t x = 0; x < width; ++x) {
      const uint8_t* p = bytes.data() + pixels_at + size_t(y) * bytes_per_line + x * step;
      uint32_t value = 0;
      for (size_t b = 0; b < step; ++b) value |= uint32_t(p[b]) << (byte_order == 0 ? 8 * b : 8 * (step - 1 - b));
      image.at<cv::Vec3b>(int(y), int(x)) = cv::Vec3b(uint8_t((value & blue_mask) >> blue_shift),
                                                      uint8_t((value & green_mask) >> green_shift),
                                                      uint8_t((value & red_mask) >> red_shift));
    }
  return image;
}

int check_capture(const std::filesystem::path& xwd, const std::filesystem::path& png) {
  const cv::Mat captured = read_xwd(xwd), expected = read_png(png);
  if (captured.size() != expected.size()) {
    std::printf("FAIL: the window is %dx%d, the picture %dx%d\n", captured.cols, captured.rows, expected.cols,
                expected.rows);
    return 1;
  }
  const double psnr = psnr_db(captured, expected);
  std::printf("window capture against %s: %.2f dB, largest difference %.0f\n", png.filename().c_str(), psnr,
              cv::norm(captured, expected, cv::NORM_INF));
  // The picture is copied into the swapchain byte for byte: anything but an exact match is a
  // wrong format, offset or stale frame.
  if (psnr < 60) {
    std::printf("FAIL: the window does not show the picture\n");
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string mode = argc > 1 ? argv[1] : "";
    if (mode == "frames" && argc == 7)
      return check_frames(argv[2], std::stoi(argv[3]), std::stoi(argv[4]), std::stoi(argv[5]), std::stod(argv[6])) ? 1 : 0;
    if (mode == "capture" && argc == 4) return check_capture(argv[2], argv[3]);
    std::fprintf(stderr, "usage: check_pictures frames DIR COUNT PANEL_WIDTH PANEL_HEIGHT MIN_PSNR_DB | capture XWD PNG\n");
    return 2;
  } catch (const std::exception& e) {
    std::printf("FAIL: %s\n", e.what());
    return 1;
  }
}
