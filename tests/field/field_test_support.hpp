#pragma once
// Helpers shared by the field tests: point sets, device round trips, tolerant comparison.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "support/field_reference.hpp"
#include "slaim/field/neural_field.hpp"
#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/context.hpp"

namespace slaim::field::test {

using Point = std::array<double, 3>;

// A small grid with both dense (coarse) and hashed (fine) levels.
inline FieldConfig small_config() {
  FieldConfig c;
  c.grid.levels = 16;
  c.grid.features_per_level = 2;
  c.grid.log2_table_size = 12;
  c.grid.base_resolution = 4;
  c.grid.finest_resolution = 96;
  c.grid.max_active_level = 16;
  c.grid.seed = 3;
  return c;
}

// Decoders wider than the default: two words of the first ReLU mask, part of a second of the
// other's, and hidden widths that are not a multiple of 8.
inline FieldConfig wide_config() {
  FieldConfig c = small_config();
  c.geometry_hidden = 64;
  c.colour_hidden = 40;
  return c;
}

// The encodings the decoders' kernels run themselves: levels past max_active_level (level 5 is
// the second half of an input texel), and one or four features a level.
inline std::vector<std::pair<std::string, FieldConfig>> encoding_configs() {
  FieldConfig coarse = small_config();
  coarse.grid.max_active_level = 5;
  FieldConfig one_feature = small_config();
  one_feature.grid.features_per_level = 1;
  FieldConfig four_features = small_config();
  four_features.grid.levels = 8;
  four_features.grid.features_per_level = 4;
  four_features.grid.max_active_level = 7;
  return {{"small", small_config()},
          {"wide", wide_config()},
          {"max_active_level 5", coarse},
          {"one feature a level", one_feature},
          {"four features a level", four_features}};
}

inline float to_float(double v) { return static_cast<float>(v); }

// Random points plus points on cell faces of every level, on the cube's faces and corners.
inline std::vector<Point> test_points(const HashGridConfig& grid, uint32_t random_count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  std::vector<Point> points;
  for (uint32_t i = 0; i < random_count; ++i) points.push_back({uniform(rng), uniform(rng), uniform(rng)});
  std::uniform_int_distribution<int> pick(0, 2);
  for (const GridLevel& level : grid_levels(grid)) {
    // x*s + 0.5 = k: on a face between cells k-1 and k of this level.
    std::uniform_int_distribution<int> face(1, static_cast<int>(std::floor(level.scale)));
    auto on_face = [&] { return to_float((face(rng) - 0.5) / level.scale); };
    for (int k = 0; k < 3; ++k) {
      Point p{uniform(rng), uniform(rng), uniform(rng)};
      p[pick(rng)] = on_face();
      points.push_back(p);
    }
    points.push_back({on_face(), on_face(), on_face()});  // a cell corner
  }
  for (int c = 0; c < 8; ++c) points.push_back({double(c & 1), double((c >> 1) & 1), double((c >> 2) & 1)});
  for (int d = 0; d < 3; ++d)
    for (double v : {0.0, 1.0}) {
      Point p{uniform(rng), uniform(rng), uniform(rng)};
      p[d] = v;
      points.push_back(p);
    }
  return points;
}

inline std::vector<float> as_vec4(const std::vector<Point>& points) {
  std::vector<float> out;
  for (const Point& p : points) out.insert(out.end(), {float(p[0]), float(p[1]), float(p[2]), 1.0f});
  return out;
}

inline gpu::Buffer upload_floats(gpu::Context& context, const std::vector<float>& values, const char* name) {
  gpu::Buffer b(context, std::max<size_t>(values.size(), 1) * sizeof(float), name);
  if (!values.empty()) b.upload(values);
  return b;
}

inline gpu::Buffer count_buffer(gpu::Context& context, uint32_t n) {
  gpu::Buffer b(context, 256, "sample count");
  b.upload(std::vector<uint32_t>{n});
  return b;
}

// |gpu - ref| <= rel * max(|ref|, rms(ref)): relative per element, with the array's RMS as
// the floor so that entries cancelling to near zero are judged at the array's scale.
inline void expect_close(const std::vector<float>& gpu, const std::vector<double>& ref, double rel, const char* what) {
  ASSERT_EQ(gpu.size(), ref.size()) << what;
  double sum = 0;
  size_t nonzero = 0;
  for (double r : ref)
    if (r != 0) sum += r * r, ++nonzero;
  double rms = nonzero ? std::sqrt(sum / nonzero) : 0.0;
  size_t failures = 0;
  for (size_t i = 0; i < ref.size(); ++i) {
    double tolerance = rel * std::max(std::abs(ref[i]), rms);
    if (!(std::abs(double(gpu[i]) - ref[i]) <= tolerance)) {
      if (++failures <= 8)
        ADD_FAILURE() << what << "[" << i << "]: device " << gpu[i] << ", reference " << ref[i] << ", tolerance "
                      << tolerance;
    }
  }
  EXPECT_EQ(failures, 0u) << what << ": " << failures << " of " << ref.size() << " differ (rms " << rms << ")";
}

}  // namespace slaim::field::test
