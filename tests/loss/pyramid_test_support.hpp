#pragma once
#include <cstdint>
#include <random>

#include "slaim/frame.hpp"

namespace slaim::loss::test {

// Random colour, and depth invalid on about a seventh of the pixels, so that medians skip holes.
inline Frame random_frame(uint32_t width, uint32_t height, uint32_t seed) {
  Frame frame;
  frame.intrinsics.width = width;
  frame.intrinsics.height = height;
  std::mt19937 rng(seed);
  frame.rgb.resize(size_t(width) * height * 3);
  for (auto& c : frame.rgb) c = rng() % 256;
  frame.depth.resize(size_t(width) * height);
  for (auto& d : frame.depth) d = (rng() % 7 == 0) ? 0.0f : 0.5f + (rng() % 1000) * 1e-3f;
  return frame;
}

}  // namespace slaim::loss::test
