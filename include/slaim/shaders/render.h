#ifndef SLAIM_SHADERS_RENDER_H
#define SLAIM_SHADERS_RENDER_H
#include "interface.h"
#include "loss.h"

SLAIM_SHADER_NAMESPACE_BEGIN

// Layouts in buffers (all std430, whole vec4s):
//   RayRequest   vec4 (u, v, frame slot as float bits, measured depth or 0)
//   PoseState    6 x vec4 per slot: rows of [R | t], then rows of the left Jacobian J_l(omega)
//   RayState     2 x vec4 per ray: (origin_u.xyz, z_near), (direction_u.xyz, z_far), where the
//                unit-cube point at depth z (metres along the camera axis) is origin_u + z*direction_u
//   Sample       vec4 (unit-cube xyz, z)

// pose_compose.comp: 0 base poses (3 vec4 rows [R0|t0]), 1 offsets (6 floats: omega, tau),
// 2 pose states.
struct PoseComposePush {
  uint slot_count;
};
SLAIM_CHECK_PUSH(PoseComposePush, (slot_count))

// render_rays.comp: 0 requests, 1 pose states, 2 ray states.
struct RaysPush {
  uint ray_count;
  float fx, fy, cx, cy;
  float box_min_x, box_min_y, box_min_z;
  float inverse_side;  // unit-cube units per metre
  float z_near, z_far;  // metres along the camera axis
  float depth_band;     // rays with a measured depth d march only [d - band, d + band]; 0 = whole ray
  float depth_band_behind;  // depth_band 0: rays with a measured depth d end at d + this; 0 = whole ray
};
SLAIM_CHECK_PUSH(RaysPush, (ray_count, fx, fy, cx, cy, box_min_x, box_min_y, box_min_z,
                            inverse_side, z_near, z_far, depth_band, depth_band_behind))

// march.comp (variants march_count, march_write): 0 ray states, 1 occupancy bits, 2 coarse
// occupancy bits, 3 requests, 4 counts (count) or offsets (write), 5 samples and 6 per-sample
// step lengths dt (write only).
struct MarchPush {
  uint ray_count;
  uint max_samples;
  uint grid_resolution;
  float step;          // unit-cube length between samples (the smallest with a cone angle)
  uint coarse_block;   // fine cells per side of a coarse cell; 0 walks without the coarse level
  uint guided_samples; // evenly spaced samples within fine_band of the measured depth; 0 = off
  float fine_band;     // metres either side of the measured depth
  float cone_angle;    // step = clamp(unit-cube distance * cone_angle, step, max_step); 0 = fixed
  float max_step;      // unit-cube length, the largest cone step
};
SLAIM_CHECK_PUSH(MarchPush, (ray_count, max_samples, grid_resolution, step, coarse_block, guided_samples,
                             fine_band, cone_angle, max_step))

// composite_forward.comp: 0 offsets (ray_count + 1), 1 density, 2 rgb, 3 samples,
// 4 per-sample weights, 5 per-ray colour (rgb, opacity), 6 requests,
// 7 per-ray depth cells (depth, ray index as float bits, measured depth (0: invalid), used samples),
// 8 per-sample step lengths dt, 9 per-ray live samples (uint: those before the early stop).
struct CompositePush {
  uint ray_count;
  float transmittance_floor;
};
SLAIM_CHECK_PUSH(CompositePush, (ray_count, transmittance_floor))

// share_gather.comp, for batches whose overlapping patches share rays.
// share_gather_forward, per patch-major position: 0 patch rays (uint per position), 1 per-ray
// colour, 2 per-ray depth cells, 3 patch-major colour, 4 patch-major depth cells (y = position).
// share_gather_backward, per ray: 0 inverse offsets (ray_count + 1), 1 positions of each ray in
// increasing order, 2 patch-major grad colour, 3 patch-major grad depth, 4 per-ray grad colour,
// 5 per-ray grad depth.
struct ShareGatherPush {
  uint count;  // positions (forward) or rays (backward)
};
SLAIM_CHECK_PUSH(ShareGatherPush, (count))

// share_gather_tiled_forward / _backward, for a batch of whole tiles of loss pixels
// (loss::TileLayout), whose maps follow from the layout. Forward, per patch-major position:
// 0 per-ray colour, 1 per-ray depth cells, 2 patch-major colour, 3 patch-major depth cells.
// Backward, per ray: 0 patch-major grad colour, 1 patch-major grad depth, 2 per-ray grad
// colour, 3 per-ray grad depth.
struct ShareGatherTiledPush {
  uint count;  // positions (forward) or rays (backward)
  uint tile;
  uint side;
  uint stride;
  uint ray_side;
};
SLAIM_CHECK_PUSH(ShareGatherTiledPush, (count, tile, side, stride, ray_side))

// composite_backward.comp: 0 offsets, 1 density, 2 rgb, 3 samples, 4 weights, 5 requests,
// 6 grad colour, 7 grad depth, 8 grad density, 9 grad rgb (vec4), 10 per-ray KL loss,
// 11 per-sample step lengths dt, 12 per-ray multiplicity (patch-major positions using the ray,
// as uint), which weights its KL term so that shared rays count as often as they are used,
// 13 batch counts (loss.h).
struct CompositeBackwardPush {
  uint ray_count;
  float kl_weight;  // lambda_KL; divided by the batch's patch-major positions with valid depth
  uint target;      // SLAIM_KL_TARGET_* (loss.h)
  float sharpness;  // S
  float sigma;      // sigma_d (metres)
  float integral_a, integral_b;
  float log_epsilon;
  float support;    // target is zero beyond support * sigma from its centre
  float transmittance_floor;
};
SLAIM_CHECK_PUSH(CompositeBackwardPush, (ray_count, kl_weight, target, sharpness, sigma, integral_a,
                                         integral_b, log_epsilon, support, transmittance_floor))

// live_samples.comp, per ray: 0 offsets, 1 live counts, 2 their exclusive scan, 3 the live
// sample index (uint per live sample).
struct LiveSamplesPush {
  uint ray_count;
};
SLAIM_CHECK_PUSH(LiveSamplesPush, (ray_count))

// pose_ray_gradients.comp: 0 ray states, 1 offsets, 2 samples, 3 position gradients (vec4),
// 4 per-ray pose gradients (2 vec4: left rotation, translation), 5 per-ray live samples: only
// those have position gradients.
struct PoseRayPush {
  uint ray_count;
  float inverse_side;
};
SLAIM_CHECK_PUSH(PoseRayPush, (ray_count, inverse_side))

// pose_reduce.comp: 0 per-ray pose gradients, 1 slot ray ranges (uvec2), 2 pose states,
// 3 offset gradients (6 floats per slot, accumulated).
struct PoseReducePush {
  uint slot_count;
};
SLAIM_CHECK_PUSH(PoseReducePush, (slot_count))

// Occupancy grid (occupancy_*.comp). Optical thickness v per fine cell is stored as the bits of
// a non-negative float, so that atomicMax on uint is an exact float max.
// occupancy_seed.comp: 0 thickness, 1 newly seen bits; v = max(v, value) on newly seen cells.
// occupancy_decay.comp: 0 thickness; v *= decay.
struct OccupancyCellPush {
  uint cell_count;
  float value;  // seed value or decay factor
};
SLAIM_CHECK_PUSH(OccupancyCellPush, (cell_count, value))

// occupancy_scatter.comp (indirect over the sample count): 0 samples, 1 density, 2 sample dt,
// 3 sample count (one uint), 4 thickness; v = max(v, sigma dt) in each sample's cell.
struct OccupancyScatterPush {
  uint resolution;
};
SLAIM_CHECK_PUSH(OccupancyScatterPush, (resolution))

// occupancy_threshold.comp, one invocation per 32-cell word: 0 thickness, 1 thickness sum (one
// float), 2 forced bits, 3 seen bits, 4 output bits = ((v > min(cap, mean)) & seen) | forced.
struct OccupancyThresholdPush {
  uint word_count;
  float inverse_cell_count;
  float threshold_cap;
};
SLAIM_CHECK_PUSH(OccupancyThresholdPush, (word_count, inverse_cell_count, threshold_cap))

// occupancy_coarse.comp, one invocation per 32-cell word of the coarse level: 0 fine bits,
// 1 coarse bits; a coarse cell is occupied when any of its block^3 fine cells is.
struct OccupancyCoarsePush {
  uint resolution;         // fine cells per side
  uint block;              // fine cells per coarse cell side; 8, and the resolution a multiple of it
  uint coarse_word_count;
};
SLAIM_CHECK_PUSH(OccupancyCoarsePush, (resolution, block, coarse_word_count))

SLAIM_SHADER_NAMESPACE_END

#endif
