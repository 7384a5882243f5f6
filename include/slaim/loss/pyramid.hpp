#pragma once
// The Gaussian pyramid of SLAIM's coarse-to-fine loss (paper Sec. 3.3): reduce = 5-tap
// [1,4,6,4,1]/16 separable blur then every second pixel; depth by the median of the valid
// values of each 5x5 window. A loss pixel at level l covers a (2^(l+2)-3)^2 patch at level 0.
#include <algorithm>
#include <array>
#include <cstdint>
#include <random>
#include <vector>

#include "slaim/frame.hpp"
#include "slaim/shaders/frames.h"

namespace slaim::loss {

uint32_t receptive_field_side(uint32_t level);

// Loss pixels drawn in square tiles of `tile` x `tile` adjacent level-l pixels, whose receptive
// fields overlap: a tile renders the (ray_side x ray_side) level-0 rays its fields cover once,
// instead of each field's side^2 rays (at level 2, tiles of 4 make 16 loss pixels of 625 rays
// where 16 lone ones take 2704). A tile of 1 is a lone loss pixel. Rays of a tile are row-major
// over its ray_side^2 grid; its loss pixels are row-major over the tile.
struct TileLayout {
  uint32_t level = 0, tile = 1;
  uint32_t side = 1;      // receptive field side at level 0
  uint32_t stride = 1;    // 2^level: level-0 pixels between neighbouring loss pixels
  uint32_t ray_side = 1;  // (tile - 1) * stride + side
  uint32_t rays_per_tile() const { return ray_side * ray_side; }
  uint32_t patches_per_tile() const { return tile * tile; }
  uint32_t positions_per_tile() const { return patches_per_tile() * side * side; }
  // Tiles for a budget of `rays` (at least one), and the patch-major positions they make.
  uint32_t tiles_for(uint32_t rays) const { return std::max(1u, rays / rays_per_tile()); }
  // Of ray coordinate r (0..ray_side-1) along one axis: how many of the tile's loss pixels
  // have receptive fields that cover it.
  uint32_t covering(uint32_t r) const {
    return shaders::slaim_tile_last_covering(r, tile, stride) + 1 - shaders::slaim_tile_first_covering(r, side, stride);
  }
};
TileLayout tile_layout(uint32_t level, uint32_t tile);
// The level-0 weights that give a level-l pixel from its patch: the 1-D composition of the
// 5-tap kernel through l reductions (length receptive_field_side(level)); the 2-D weights are
// its outer product.
std::vector<double> composed_kernel(uint32_t level);

struct ImageLevel {
  uint32_t width = 0, height = 0;
  std::vector<float> rgb;    // 3 per pixel, 0..1
  std::vector<float> depth;  // metres, 0 invalid
};

// Ground-truth pyramid of a frame, levels 0..max_level. Colour reduce uses reflect-101
// borders like cv::pyrDown; depth windows are clipped to the image.
std::vector<ImageLevel> build_pyramid(const Frame& frame, uint32_t max_level);
ImageLevel reduce_level(const ImageLevel& level);
// Lower median of the valid (> 0) values; 0 when none is valid. The same rule the GPU uses.
float median_of_valid(std::vector<float> values, int* chosen_index = nullptr);

// A batch of loss pixels at one pyramid level: each one's level-0 receptive field as rays.
// Overlapping patches of the same frame slot share their common rays: the
// rays are the distinct (slot, u, v) of the batch, and patch_rays maps each patch-major
// position (patch * side^2 + row * side + column) to its ray.
struct PatchBatch {
  uint32_t level = 0;
  uint32_t side = 1;
  std::vector<float> requests;  // per ray: u, v (level-0 pixel, centres at integers as in OpenCV intrinsics), slot bits, depth
  std::vector<float> targets;   // per patch: r, g, b, depth at level l
  std::vector<std::array<uint32_t, 2>> slot_ranges;  // rays [begin, end) of each slot
  // Per patch-major position, its ray; empty means position i is ray i (nothing shared).
  std::vector<uint32_t> patch_rays;
  // Per ray, how many patch-major positions use it (sample_patches fills it; empty: count
  // patch_rays, see ray_multiplicities).
  std::vector<uint32_t> ray_multiplicity;
  uint32_t valid_depth_patches = 0;
  uint32_t valid_depth_rays = 0;  // patch-major positions with a valid measured depth
  uint32_t ray_count() const { return static_cast<uint32_t>(requests.size() / 4); }
  uint32_t patch_count() const { return static_cast<uint32_t>(targets.size() / 4); }
  uint32_t patch_ray_count() const { return patch_rays.empty() ? ray_count() : static_cast<uint32_t>(patch_rays.size()); }
  uint32_t ray_of(uint32_t position) const { return patch_rays.empty() ? position : patch_rays[position]; }
  // The fraction of patch-major positions whose ray another position already renders.
  double shared_fraction() const {
    return patch_ray_count() ? 1.0 - double(ray_count()) / double(patch_ray_count()) : 0.0;
  }
};

enum class RaySharing { Shared, Duplicated };

// Draws `patches_per_slot[s]` loss pixels uniformly among the level-l pixels whose receptive
// field lies inside the image, `border` level-0 pixels away from its edges, for each frame slot
// s, and appends their rays slot by slot; at level 0 stratified as the device draws them
// (stratum_grid). Shared: each distinct (slot, u, v) is one ray, in
// order of first use. Duplicated: every patch-major position is its own ray (the same patches
// for the same generator state).
PatchBatch sample_patches(const std::vector<const std::vector<ImageLevel>*>& pyramids, uint32_t level,
                          const std::vector<uint32_t>& patches_per_slot, std::mt19937& rng,
                          RaySharing sharing = RaySharing::Shared, uint32_t border = 0);

// The level-l pixels [x_min, x_max] x [y_min, y_max] whose level-0 receptive field lies inside
// a width0 x height0 image, `border` level-0 pixels away from its edges; throws when none does.
struct PatchPixelRegion {
  int x_min = 0, x_max = -1, y_min = 0, y_max = -1;
};
PatchPixelRegion patch_pixel_region(uint32_t width0, uint32_t height0, uint32_t width_l, uint32_t height_l,
                                    uint32_t level, uint32_t border);

// The device sampler's draw (DevicePyramid::record_sample_patches), on the host: `patches`
// loss pixels of one frame slot from the counter-based generator at (seed, phase), in tiles of
// `tile` x `tile` (patches a multiple of tile^2; tile n's top-left loss pixel from the draws
// 2n and 2n + 1, stratified by stratum_grid). Tiles of 1: one ray per patch-major position, nothing shared; larger tiles
// share their rays (patch_rays, ray_multiplicity), however their tiles overlap. The reference
// the device sampler is tested against.
PatchBatch sample_patches_on_counter(const std::vector<ImageLevel>& pyramid, uint32_t level, uint32_t patches,
                                     uint32_t border, uint32_t seed, uint32_t phase, uint32_t slot = 0,
                                     uint32_t tile = 1);

// The strata of a draw of `tiles` tiles over a region of x_count x y_count tile origins
// (frames.h's slaim_stratified_offset): about square, as many as fit in the tiles, when a tile is
// one ray (level 0, tile 1), where the order of the rays is otherwise random; none ({0, 0}, a
// uniform draw) for larger tiles, whose rays are neighbours already and which ran slower spread
// evenly over the image (a patch's neighbours no longer share its table entries).
struct StratumGrid {
  uint32_t cells_x = 0, cells_y = 0;
};
StratumGrid stratum_grid(const TileLayout& layout, uint32_t tiles, uint32_t x_count, uint32_t y_count);

// The level-l pixels where a tile's top-left loss pixel may lie so that the whole tile's
// fields fit (patch_pixel_region shrunk by tile - 1); throws when none does.
PatchPixelRegion tile_origin_region(uint32_t width0, uint32_t height0, uint32_t width_l, uint32_t height_l,
                                    const TileLayout& layout, uint32_t border);

// Per ray, the number of patch-major positions that use it, counted from patch_rays. Throws
// when a position names no ray of the batch, a ray is unused, or a stored ray_multiplicity
// disagrees.
std::vector<uint32_t> ray_multiplicities(const PatchBatch& batch);

// The same batch with one ray per patch-major position (patch_rays and ray_multiplicity
// empty): the layout without sharing, for comparisons.
PatchBatch expand_shared_rays(const PatchBatch& batch);

}  // namespace slaim::loss
