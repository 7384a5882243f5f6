// Push constants of the frame kernels (frame_decode.comp, pyramid_reduce.comp,
// patch_sample.comp) and the counter-based generator the device patch sampler and its host
// reference share, so both draw the same pixels.
#ifndef SLAIM_SHADERS_FRAMES_H
#define SLAIM_SHADERS_FRAMES_H
#include "interface.h"
#ifdef __cplusplus
#include <algorithm>
#endif

// FrameDecodePush::colour_format and depth_format.
#define SLAIM_COLOUR_RGB8 0u   // 3 bytes per pixel, R first
#define SLAIM_COLOUR_RGBA8 1u  // 4 bytes per pixel, R first, alpha ignored
#define SLAIM_DEPTH_FLOAT32 0u  // metres, 0 (or not positive, or not finite) invalid
#define SLAIM_DEPTH_UINT16 1u   // units of depth_scale metres, 0 invalid

SLAIM_SHADER_NAMESPACE_BEGIN

// frame_decode.comp: 0 colour bytes (uint words), 1 depth bytes (uint words), 2 level-0 pixels
// (vec4 r, g, b in 0..1, depth in metres), 3 the count of pixels with valid depth (uint,
// accumulated). Byte offsets are relative to the start of each bound range.
struct FrameDecodePush {
  uint width;
  uint height;
  uint colour_format;
  uint colour_offset;      // bytes
  uint colour_row_pitch;   // bytes between rows
  uint depth_format;
  uint depth_offset;       // bytes
  uint depth_row_pitch;    // bytes between rows
  float depth_scale;       // metres per unit of SLAIM_DEPTH_UINT16
};
SLAIM_CHECK_PUSH(FrameDecodePush, (width, height, colour_format, colour_offset, colour_row_pitch, depth_format,
                                   depth_offset, depth_row_pitch, depth_scale))

// pyramid_reduce.comp: 0 the finer level, 1 the next coarser one (vec4 pixels, row-major).
// Colour: 5-tap [1 4 6 4 1]/16 separable blur with reflect-101 borders, every second pixel;
// depth: the lower median of the valid values of the 5x5 window clipped to the image.
struct PyramidReducePush {
  uint width_in;
  uint height_in;
  uint width_out;
  uint height_out;
};
SLAIM_CHECK_PUSH(PyramidReducePush, (width_in, height_in, width_out, height_out))

// patch_sample.comp, one invocation per ray of a tile (loss::TileLayout): 0 level-0 pixels,
// 1 level-l pixels, 2 ray requests (vec4 u, v, slot bits, measured depth), 3 patch targets
// (vec4 rgb, depth at level l), 4 counts (uint valid-depth patches, uint valid-depth
// patch-major positions; accumulated), 5 ray multiplicities (uint: the tile's loss pixels
// whose fields cover the ray). Tile t's top-left loss pixel is (x_min + slaim_stratified_offset(t,
// ..., 0, draw(2 t), x_count), y_min + slaim_stratified_offset(t, ..., 1, draw(2 t + 1), y_count))
// of the generator at (seed, phase); cells_x and cells_y are 0 (a uniform draw) unless a tile is
// one ray.
struct PatchSamplePush {
  uint tiles;
  uint tile;      // loss pixels per tile side
  uint side;      // receptive field side at level 0
  uint ray_side;  // rays per tile side
  uint stride;    // 2^level
  uint x_min, x_count, y_min, y_count;  // the level-l pixels where a tile may start
  uint width0;   // level-0 row length
  uint width_l;  // level-l row length
  uint seed;
  uint phase;    // phase and iteration, packed by the caller
  uint slot;     // frame slot the rays belong to
  uint first_tile;  // tiles of the batch before this draw's: where its rays and patches are written
  uint cells_x, cells_y;  // strata of the draw (loss::stratum_grid); 0: uniform over the region
};
SLAIM_CHECK_PUSH(PatchSamplePush, (tiles, tile, side, ray_side, stride, x_min, x_count, y_min, y_count, width0,
                                   width_l, seed, phase, slot, first_tile, cells_x, cells_y))

SLAIM_SHADER_NAMESPACE_END

// The generator: a stateless hash of (seed, phase, counter), so the same draw comes out
// wherever and in whatever order it is evaluated (the avalanche rounds of the "lowbias32"
// integer hash, applied to a mix of the three words).
#ifdef __cplusplus
namespace slaim::shaders {
inline uint32_t slaim_hash32(uint32_t x) {
#else
uint slaim_hash32(uint x) {
#endif
  x ^= x >> 16;
  x *= 0x7feb352du;
  x ^= x >> 15;
  x *= 0x846ca68bu;
  x ^= x >> 16;
  return x;
}
#ifdef __cplusplus
inline uint32_t slaim_counter_draw(uint32_t seed, uint32_t phase, uint32_t counter) {
#else
uint slaim_counter_draw(uint seed, uint phase, uint counter) {
#endif
  return slaim_hash32(slaim_hash32(slaim_hash32(seed) ^ phase) ^ counter);
}

// Stratified draws: the region's count_x x count_y pixels are split into cells_x x cells_y
// strata of equal size; tile n of each whole round of cells_x * cells_y tiles takes a uniform
// pixel of stratum n mod (cells_x * cells_y), the strata in serpentine row order, and tiles past
// the last whole round take a uniform pixel of the whole region (as every tile does when cells_x
// is 0). Every pixel is drawn as often as by a uniform draw, a round covers the image evenly,
// and consecutive tiles are neighbours in the image, so the samples of consecutive rays meet
// the same hash-grid entries one after another. The offset into the region along `axis` (0: x,
// 1: y) of tile n, from its draw (stratum s of c over a count takes the pixels s * count / c ..
// (s + 1) * count / c, those on a boundary shared in proportion).
#ifdef __cplusplus
inline uint32_t slaim_stratified_offset(uint32_t n, uint32_t tiles, uint32_t cells_x, uint32_t cells_y, uint32_t axis,
                                        uint32_t draw, uint32_t count) {
#else
uint slaim_stratified_offset(uint n, uint tiles, uint cells_x, uint cells_y, uint axis, uint draw, uint count) {
#endif
  uint strata = cells_x * cells_y;
  if (strata == 0u || n >= tiles / strata * strata) return draw % count;
  uint stratum = n % strata;
  uint row = stratum / cells_x, column = stratum % cells_x;
  if ((row & 1u) != 0u) column = cells_x - 1u - column;
  uint cell = axis == 0u ? column : row, cells = axis == 0u ? cells_x : cells_y;
  return (cell * count + draw % count) / cells;
}

// Along one axis of a tile of loss pixels (loss::TileLayout: `tile` pixels, `stride` level-0
// pixels apart, each field `side` wide), the first and the last of the tile's pixels whose
// fields cover ray coordinate r (0 .. ray_side - 1). The device draw counts a ray's uses with
// them and the tiled gathers walk its positions; loss::TileLayout is their host side.
#ifdef __cplusplus
inline uint32_t slaim_tile_first_covering(uint32_t r, uint32_t side, uint32_t stride) {
#else
uint slaim_tile_first_covering(uint r, uint side, uint stride) {
#endif
  return r >= side ? (r - side) / stride + 1u : 0u;
}
#ifdef __cplusplus
inline uint32_t slaim_tile_last_covering(uint32_t r, uint32_t tile, uint32_t stride) {
  return std::min(tile - 1u, r / stride);
}
#else
uint slaim_tile_last_covering(uint r, uint tile, uint stride) { return min(tile - 1u, r / stride); }
#endif
#ifdef __cplusplus
}  // namespace slaim::shaders
#endif

#endif
