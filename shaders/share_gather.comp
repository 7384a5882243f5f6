#version 450
#extension GL_GOOGLE_include_directive : require
//! variant share_gather_forward
//! variant share_gather_backward -DBACKWARD
// Overlapping patches share rays. Forward: each patch-major position reads its ray's colour
// and depth cell, the cell then naming the position, so that the median chain chooses a
// position. Backward: each ray sums the gradients of its positions in increasing order
// (host-built inverse index), a fixed order with no atomics, so the result is reproducible.
#include "common.glsl"
#include "render.h"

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
