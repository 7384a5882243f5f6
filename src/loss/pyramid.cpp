#include "slaim/loss/pyramid.hpp"

#include "slaim/shaders/frames.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace slaim::loss {
namespace {
constexpr double kTaps[5] = {1 / 16.0, 4 / 16.0, 6 / 16.0, 4 / 16.0, 1 / 16.0};

int reflect101(int i, int n) {
  if (n == 1) return 0;
  while (i < 0 || i >= n) i = i < 0 ? -i : 2 * n - 2 - i;
  return i;
}

// Appends the level-l target of loss pixel (x, y) of `target` and visits the level-0 pixels
// (u, v, measured depth) of its receptive field in patch-major order, counting valid depths.
template <class VisitRay>
void append_patch(PatchBatch& batch, const ImageLevel& base, const ImageLevel& target, int x, int y, VisitRay&& visit) {
  const int half = static_cast<int>(receptive_field_side(batch.level) / 2), stride = 1 << batch.level;
  const size_t t = size_t(y) * target.width + x;
  const float depth = target.depth[t];
  batch.targets.insert(batch.targets.end(), {target.rgb[3 * t], target.rgb[3 * t + 1], target.rgb[3 * t + 2], depth});
  if (depth > 0) ++batch.valid_depth_patches;
  for (int i = -half; i <= half; ++i)
    for (int j = -half; j <= half; ++j) {
      const int u = stride * x + j, v = stride * y + i;
      const float d = base.depth[size_t(v) * base.width + u];
      if (d > 0) ++batch.valid_depth_rays;
      visit(u, v, d);
    }
}
}  // namespace

uint32_t receptive_field_side(uint32_t level) { return (1u << (level + 2)) - 3; }

TileLayout tile_layout(uint32_t level, uint32_t tile) {
  if (tile == 0) throw std::invalid_argument("a tile of loss pixels needs at least one pixel a side");
  TileLayout layout;
  layout.level = level;
  layout.tile = tile;
  layout.side = receptive_field_side(level);
  layout.stride = 1u << level;
  layout.ray_side = (tile - 1) * layout.stride + layout.side;
  return layout;
}

std::vector<double> composed_kernel(uint32_t level) {
  std::vector<double> weights{1.0};
  for (uint32_t l = 0; l < level; ++l) {
    // One more reduction below: each current tap at position i spreads over 2i-2..2i+2.
    std::vector<double> finer(2 * weights.size() + 3, 0.0);
    for (size_t i = 0; i < weights.size(); ++i)
      for (int t = 0; t < 5; ++t) finer[2 * i + t] += weights[i] * kTaps[t];
    weights = std::move(finer);
  }
  return weights;
}

float median_of_valid(std::vector<float> values, int* chosen_index) {
  std::vector<std::pair<float, int>> valid;
  for (size_t i = 0; i < values.size(); ++i)
    if (values[i] > 0.0f) valid.emplace_back(values[i], static_cast<int>(i));
  if (valid.empty()) {
    if (chosen_index) *chosen_index = -1;
    return 0.0f;
  }
  std::stable_sort(valid.begin(), valid.end(), [](auto& a, auto& b) { return a.first < b.first; });
  const auto& m = valid[(valid.size() - 1) / 2];
  if (chosen_index) *chosen_index = m.second;
  return m.first;
}

ImageLevel reduce_level(const ImageLevel& in) {
  ImageLevel out;
  out.width = (in.width + 1) / 2;
  out.height = (in.height + 1) / 2;
  out.rgb.assign(size_t(out.width) * out.height * 3, 0.0f);
  out.depth.assign(size_t(out.width) * out.height, 0.0f);
  int w = static_cast<int>(in.width), h = static_cast<int>(in.height);
  std::vector<float> window;
  for (uint32_t y = 0; y < out.height; ++y) {
    for (uint32_t x = 0; x < out.width; ++x) {
      double c[3] = {0, 0, 0};
      window.clear();
      for (int i = 0; i < 5; ++i) {
        for (int j = 0; j < 5; ++j) {
          int sy = 2 * int(y) + i - 2, sx = 2 * int(x) + j - 2;
          int ry = reflect101(sy, h), rx = reflect101(sx, w);
          double k = kTaps[i] * kTaps[j];
          for (int ch = 0; ch < 3; ++ch) c[ch] += k * in.rgb[(size_t(ry) * w + rx) * 3 + ch];
          if (sy >= 0 && sy < h && sx >= 0 && sx < w) window.push_back(in.depth[size_t(sy) * w + sx]);
        }
      }
      size_t o = size_t(y) * out.width + x;
      for (int ch = 0; ch < 3; ++ch) out.rgb[o * 3 + ch] = static_cast<float>(c[ch]);
      out.depth[o] = median_of_valid(window);
    }
  }
  return out;
}

std::vector<ImageLevel> build_pyramid(const Frame& frame, uint32_t max_level) {
  const Intrinsics& k = frame.intrinsics;
  size_t pixels = size_t(k.width) * k.height;
  if (frame.rgb.size() != pixels * 3 || frame.depth.size() != pixels)
    throw std::invalid_argument("frame " + std::to_string(frame.index) + " has images of the wrong size");
  std::vector<ImageLevel> levels(1);
  levels[0].width = k.width;
  levels[0].height = k.height;
  levels[0].rgb.resize(pixels * 3);
  for (size_t i = 0; i < pixels * 3; ++i) levels[0].rgb[i] = frame.rgb[i] / 255.0f;
  levels[0].depth = frame.depth;
  for (uint32_t l = 1; l <= max_level; ++l) levels.push_back(reduce_level(levels.back()));
  return levels;
}

PatchBatch sample_patches(const std::vector<const std::vector<ImageLevel>*>& pyramids, uint32_t level,
                          const std::vector<uint32_t>& patches_per_slot, std::mt19937& rng, RaySharing sharing,
                          uint32_t border) {
  if (patches_per_slot.size() != pyramids.size())
    throw std::invalid_argument("sample_patches needs one patch count per pyramid, got " +
                                std::to_string(patches_per_slot.size()) + " for " + std::to_string(pyramids.size()));
  PatchBatch batch;
  batch.level = level;
  batch.side = receptive_field_side(level);
  std::unordered_map<uint64_t, uint32_t> ray_of_pixel;  // (v, u) of the current slot -> ray
  for (size_t slot = 0; slot < pyramids.size(); ++slot) {
    const auto& pyramid = *pyramids[slot];
    if (pyramid.size() <= level) throw std::invalid_argument("pyramid has too few levels");
    const ImageLevel& base = pyramid[0];
    const ImageLevel& target = pyramid[level];
    const PatchPixelRegion region = patch_pixel_region(base.width, base.height, target.width, target.height, level, border);
    std::uniform_int_distribution<int> px(region.x_min, region.x_max), py(region.y_min, region.y_max);
    const uint32_t x_count = uint32_t(region.x_max - region.x_min + 1), y_count = uint32_t(region.y_max - region.y_min + 1);
    const uint32_t tiles = patches_per_slot[slot];
    const StratumGrid strata = stratum_grid(tile_layout(level, 1), tiles, x_count, y_count);
    uint32_t begin = batch.ray_count();
    uint32_t slot_bits = static_cast<uint32_t>(slot);
    float slot_float;
    std::memcpy(&slot_float, &slot_bits, 4);
    ray_of_pixel.clear();
    for (uint32_t n = 0; n < tiles; ++n) {
      const uint32_t draw_x = uint32_t(px(rng) - region.x_min), draw_y = uint32_t(py(rng) - region.y_min);
      const int x =
          region.x_min + int(shaders::slaim_stratified_offset(n, tiles, strata.cells_x, strata.cells_y, 0, draw_x, x_count));
      const int y =
          region.y_min + int(shaders::slaim_stratified_offset(n, tiles, strata.cells_x, strata.cells_y, 1, draw_y, y_count));
      append_patch(batch, base, target, x, y, [&](int u, int v, float d) {
        uint64_t pixel = (uint64_t(uint32_t(v)) << 32) | uint32_t(u);
        auto [at, inserted] = ray_of_pixel.try_emplace(pixel, batch.ray_count());
        if (inserted) {
          batch.requests.insert(batch.requests.end(), {float(u), float(v), slot_float, d});
          batch.ray_multiplicity.push_back(0);
        }
        ++batch.ray_multiplicity[at->second];
        batch.patch_rays.push_back(at->second);
      });
    }
    batch.slot_ranges.push_back({begin, batch.ray_count()});
  }
  return sharing == RaySharing::Shared ? batch : expand_shared_rays(batch);
}

StratumGrid stratum_grid(const TileLayout& layout, uint32_t tiles, uint32_t x_count, uint32_t y_count) {
  if (layout.rays_per_tile() != 1 || tiles == 0 || x_count == 0 || y_count == 0) return {};
  const double square_side = std::sqrt(double(tiles) * double(x_count) / double(y_count));
  const uint32_t cells_x = std::clamp(uint32_t(std::lround(square_side)), 1u, std::min(x_count, tiles));
  const uint32_t cells_y = std::clamp(tiles / cells_x, 1u, y_count);
  return {cells_x, cells_y};
}

PatchPixelRegion tile_origin_region(uint32_t width0, uint32_t height0, uint32_t width_l, uint32_t height_l,
                                    const TileLayout& layout, uint32_t border) {
  PatchPixelRegion region = patch_pixel_region(width0, height0, width_l, height_l, layout.level, border);
  region.x_max -= int(layout.tile) - 1;
  region.y_max -= int(layout.tile) - 1;
  if (region.x_max < region.x_min || region.y_max < region.y_min)
    throw std::invalid_argument("image too small for tiles of " + std::to_string(layout.tile) + " x " +
                                std::to_string(layout.tile) + " loss pixels at pyramid level " + std::to_string(layout.level));
  return region;
}

PatchPixelRegion patch_pixel_region(uint32_t width0, uint32_t height0, uint32_t width_l, uint32_t height_l,
                                    uint32_t level, uint32_t border) {
  // Level-l pixel x has its level-0 centre at stride * x; its field must fit the image.
  const int half = static_cast<int>(receptive_field_side(level) / 2), stride = 1 << level;
  const int reach = half + static_cast<int>(border);
  PatchPixelRegion region;
  region.x_min = region.y_min = (reach + stride - 1) / stride;
  region.x_max = std::min((int(width0) - 1 - reach) / stride, int(width_l) - 1);
  region.y_max = std::min((int(height0) - 1 - reach) / stride, int(height_l) - 1);
  if (int(width0) - 1 - reach < 0 || int(height0) - 1 - reach < 0 || region.x_max < region.x_min ||
      region.y_max < region.y_min)
    throw std::invalid_argument("image too small for pyramid level " + std::to_string(level) +
                                (border ? " with a border of " + std::to_string(border) + " pixels" : std::string()));
  return region;
}

PatchBatch sample_patches_on_counter(const std::vector<ImageLevel>& pyramid, uint32_t level, uint32_t patches,
                                     uint32_t border, uint32_t seed, uint32_t phase, uint32_t slot, uint32_t tile) {
  if (pyramid.size() <= level) throw std::invalid_argument("pyramid has too few levels");
  const TileLayout layout = tile_layout(level, tile);
  if (patches % layout.patches_per_tile() != 0)
    throw std::invalid_argument(std::to_string(patches) + " loss pixels do not make whole tiles of " +
                                std::to_string(tile) + " x " + std::to_string(tile));
  const ImageLevel& base = pyramid[0];
  const ImageLevel& target = pyramid[level];
  const PatchPixelRegion region = tile_origin_region(base.width, base.height, target.width, target.height, layout, border);
  PatchBatch batch;
  batch.level = level;
  batch.side = layout.side;
  const uint32_t x_count = uint32_t(region.x_max - region.x_min + 1), y_count = uint32_t(region.y_max - region.y_min + 1);
  float slot_float;
  std::memcpy(&slot_float, &slot, 4);
  const uint32_t tiles = patches / layout.patches_per_tile();
  const StratumGrid strata = stratum_grid(layout, tiles, x_count, y_count);
  const int half = int(layout.side / 2), stride = int(layout.stride);
  for (uint32_t n = 0; n < tiles; ++n) {
    const int x = region.x_min + int(shaders::slaim_stratified_offset(n, tiles, strata.cells_x, strata.cells_y, 0,
                                                                      shaders::slaim_counter_draw(seed, phase, 2 * n),
                                                                      x_count));
    const int y = region.y_min + int(shaders::slaim_stratified_offset(n, tiles, strata.cells_x, strata.cells_y, 1,
                                                                      shaders::slaim_counter_draw(seed, phase, 2 * n + 1),
                                                                      y_count));
    if (tile == 1) {
      append_patch(batch, base, target, x, y, [&](int u, int v, float d) {
        batch.requests.insert(batch.requests.end(), {float(u), float(v), slot_float, d});
      });
      continue;
    }
    const uint32_t first_ray = batch.ray_count();
    for (uint32_t ry = 0; ry < layout.ray_side; ++ry)
      for (uint32_t rx = 0; rx < layout.ray_side; ++rx) {
        const int u = stride * x + int(rx) - half, v = stride * y + int(ry) - half;
        batch.requests.insert(batch.requests.end(), {float(u), float(v), slot_float, base.depth[size_t(v) * base.width + u]});
        batch.ray_multiplicity.push_back(layout.covering(rx) * layout.covering(ry));
      }
    for (uint32_t j = 0; j < tile; ++j)
      for (uint32_t i = 0; i < tile; ++i) {
        uint32_t local = 0;
        append_patch(batch, base, target, x + int(i), y + int(j), [&](int, int, float) {
          const uint32_t a = local % layout.side, b = local / layout.side;
          batch.patch_rays.push_back(first_ray + (j * layout.stride + b) * layout.ray_side + i * layout.stride + a);
          ++local;
        });
      }
  }
  batch.slot_ranges.push_back({0, batch.ray_count()});
  return batch;
}

std::vector<uint32_t> ray_multiplicities(const PatchBatch& batch) {
  const uint32_t rays = batch.ray_count();
  if (!batch.patch_rays.empty() && batch.patch_rays.size() != size_t(batch.patch_count()) * batch.side * batch.side)
    throw std::invalid_argument("patch batch has " + std::to_string(batch.patch_rays.size()) +
                                " patch ray entries, expected patches x side^2 = " +
                                std::to_string(size_t(batch.patch_count()) * batch.side * batch.side));
  std::vector<uint32_t> counts(rays, 0u);
  for (uint32_t position = 0; position < batch.patch_ray_count(); ++position) {
    const uint32_t ray = batch.ray_of(position);
    if (ray >= rays)
      throw std::invalid_argument("patch position " + std::to_string(position) + " names ray " + std::to_string(ray) +
                                  " of a batch of " + std::to_string(rays));
    ++counts[ray];
  }
  for (uint32_t ray = 0; ray < rays; ++ray)
    if (counts[ray] == 0) throw std::invalid_argument("ray " + std::to_string(ray) + " of the patch batch is used by no patch");
  if (!batch.ray_multiplicity.empty() && batch.ray_multiplicity != counts)
    throw std::invalid_argument("patch batch ray_multiplicity disagrees with its patch_rays");
  return counts;
}

PatchBatch expand_shared_rays(const PatchBatch& batch) {
  PatchBatch out;
  out.level = batch.level;
  out.side = batch.side;
  out.targets = batch.targets;
  out.valid_depth_patches = batch.valid_depth_patches;
  out.valid_depth_rays = batch.valid_depth_rays;
  const uint32_t positions = batch.patch_ray_count();
  out.requests.reserve(size_t(positions) * 4);
  // Positions are patch-major and each patch lies in one slot, so a slot's positions are
  // contiguous; the slot of a position is that of its ray.
  size_t slot = 0;
  uint32_t begin = 0;
  for (uint32_t position = 0; position < positions; ++position) {
    const uint32_t ray = batch.ray_of(position);
    while (slot < batch.slot_ranges.size() && ray >= batch.slot_ranges[slot][1]) {
      out.slot_ranges.push_back({begin, position});
      begin = position;
      ++slot;
    }
    if (slot == batch.slot_ranges.size() || ray < batch.slot_ranges[slot][0])
      throw std::invalid_argument("patch batch positions are not grouped by slot");
    out.requests.insert(out.requests.end(), batch.requests.begin() + 4 * size_t(ray),
                        batch.requests.begin() + 4 * size_t(ray) + 4);
  }
  for (; slot < batch.slot_ranges.size(); ++slot) {
    out.slot_ranges.push_back({begin, positions});
    begin = positions;
  }
  return out;
}

}  // namespace slaim::loss
