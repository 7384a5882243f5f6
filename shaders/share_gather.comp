#version 450
#extension GL_GOOGLE_include_directive : require
//! variant share_gather_forward
//! variant share_gather_backward -DBACKWARD
//! variant share_gather_tiled_forward -DTILED
//! variant share_gather_tiled_backward -DTILED -DBACKWARD
// Overlapping patches share rays. Forward: each patch-major position reads its ray's colour
// and depth cell, the cell then naming the position, so that the median chain chooses a
// position. Backward: each ray sums the gradients of its positions in increasing order
// (host-built inverse index), a fixed order with no atomics, so the result is reproducible.
// TILED: the batch is whole tiles of loss pixels (loss::TileLayout), whose position -> ray map
// and its inverse follow from the layout, so no index is read.
#include "common.glsl"
#include "frames.h"
#include "render.h"

#ifdef TILED
layout(push_constant) uniform Push { ShareGatherTiledPush p; };

#ifndef BACKWARD
layout(std430, binding = 0) readonly buffer RayColour { vec4 ray_colour[]; };
layout(std430, binding = 1) readonly buffer DepthCells { vec4 depth_cells[]; };
layout(std430, binding = 2) writeonly buffer PatchColour { vec4 patch_colour[]; };
layout(std430, binding = 3) writeonly buffer PatchCells { vec4 patch_cells[]; };

void main() {
  uint position = slaim_global_index();
  if (position >= p.count) return;
  uint per_patch = p.side * p.side, per_tile = p.tile * p.tile;
  uint patch_index = position / per_patch, k = position % per_patch;
  uint tile_index = patch_index / per_tile, pixel = patch_index % per_tile;
  uint rx = (pixel % p.tile) * p.stride + k % p.side, ry = (pixel / p.tile) * p.stride + k / p.side;
  uint ray = tile_index * p.ray_side * p.ray_side + ry * p.ray_side + rx;
  patch_colour[position] = ray_colour[ray];
  vec4 cell = depth_cells[ray];
  patch_cells[position] = vec4(cell.x, uintBitsToFloat(position), cell.z, cell.w);
}
#else
layout(std430, binding = 0) readonly buffer PatchGradColour { vec4 patch_grad_colour[]; };
layout(std430, binding = 1) readonly buffer PatchGradDepth { float patch_grad_depth[]; };
layout(std430, binding = 2) writeonly buffer GradColour { vec4 grad_colour[]; };
layout(std430, binding = 3) writeonly buffer GradDepth { float grad_depth[]; };

void main() {
  uint ray = slaim_global_index();
  if (ray >= p.count) return;
  uint per_rays = p.ray_side * p.ray_side;
  uint tile_index = ray / per_rays, local = ray % per_rays;
  uint rx = local % p.ray_side, ry = local / p.ray_side;
  uint first_patch = tile_index * p.tile * p.tile;
  vec4 colour = vec4(0.0);
  float depth = 0.0;
  // Rows of pixels, then pixels within a row: the ray's positions in increasing order.
  for (uint j = slaim_tile_first_covering(ry, p.side, p.stride); j <= slaim_tile_last_covering(ry, p.tile, p.stride); ++j)
    for (uint i = slaim_tile_first_covering(rx, p.side, p.stride); i <= slaim_tile_last_covering(rx, p.tile, p.stride);
         ++i) {
      uint position = ((first_patch + j * p.tile + i) * p.side + ry - j * p.stride) * p.side + rx - i * p.stride;
      colour += patch_grad_colour[position];
      depth += patch_grad_depth[position];
    }
  grad_colour[ray] = colour;
  grad_depth[ray] = depth;
}
#endif
#else
layout(push_constant) uniform Push { ShareGatherPush p; };
#ifndef BACKWARD
layout(std430, binding = 0) readonly buffer PatchRays { uint patch_rays[]; };
layout(std430, binding = 1) readonly buffer RayColour { vec4 ray_colour[]; };
layout(std430, binding = 2) readonly buffer DepthCells { vec4 depth_cells[]; };
layout(std430, binding = 3) writeonly buffer PatchColour { vec4 patch_colour[]; };
layout(std430, binding = 4) writeonly buffer PatchCells { vec4 patch_cells[]; };

void main() {
  uint position = slaim_global_index();
  if (position >= p.count) return;
  uint ray = patch_rays[position];
  patch_colour[position] = ray_colour[ray];
  vec4 cell = depth_cells[ray];
  patch_cells[position] = vec4(cell.x, uintBitsToFloat(position), cell.z, cell.w);
}
#else
layout(std430, binding = 0) readonly buffer InverseOffsets { uint inverse_offsets[]; };
layout(std430, binding = 1) readonly buffer InversePositions { uint inverse_positions[]; };
layout(std430, binding = 2) readonly buffer PatchGradColour { vec4 patch_grad_colour[]; };
layout(std430, binding = 3) readonly buffer PatchGradDepth { float patch_grad_depth[]; };
layout(std430, binding = 4) writeonly buffer GradColour { vec4 grad_colour[]; };
layout(std430, binding = 5) writeonly buffer GradDepth { float grad_depth[]; };

void main() {
  uint ray = slaim_global_index();
  if (ray >= p.count) return;
  vec4 colour = vec4(0.0);
  float depth = 0.0;
  for (uint k = inverse_offsets[ray]; k < inverse_offsets[ray + 1]; ++k) {
    uint position = inverse_positions[k];
    colour += patch_grad_colour[position];
    depth += patch_grad_depth[position];
  }
  grad_colour[ray] = colour;
  grad_depth[ray] = depth;
}
#endif
#endif
