#version 450
#extension GL_GOOGLE_include_directive : require
//! variant patch_loss
//! variant patch_backward -DBACKWARD
// The loss at pyramid level l: each patch's level-0 rays reduced to one pixel (colour by the
// composed 5-tap kernel, depth by the median chain of depth_reduce or by the same kernel over
// the rays whose measured depth is valid), compared with the frame's level-l ground truth
// (for the Gaussian depth, the same weights over the rays' measured depths). Backward sends
// the gradient through the same weights.
#include "common.glsl"
#include "loss.h"

layout(push_constant) uniform Push { PatchPush p; };
layout(std430, binding = 0) readonly buffer Targets { vec4 targets[]; };
layout(std430, binding = 1) readonly buffer ReduceWeights { float reduce_weights[]; };
#ifndef BACKWARD
layout(std430, binding = 2) readonly buffer RayColour { vec4 ray_colour[]; };
// Median: the chain's reduced cell of each patch; Gaussian: the patch-major level-0 cells.
layout(std430, binding = 3) readonly buffer DepthCells { vec4 depth_cells[]; };
layout(std430, binding = 4) writeonly buffer RgbLosses { float rgb_losses[]; };
layout(std430, binding = 5) writeonly buffer DepthLosses { float depth_losses[]; };
layout(std430, binding = 6) writeonly buffer ReducedColour { vec4 reduced_colour[]; };
layout(std430, binding = 7) readonly buffer BatchCounts { uint valid_depth_patches; uint valid_depth_positions; };
#else
layout(std430, binding = 2) readonly buffer ReducedColour { vec4 reduced_colour[]; };
// Median: the chain's reduced cell of each patch; Gaussian: the patch-major level-0 cells.
layout(std430, binding = 3) readonly buffer DepthCells { vec4 depth_cells[]; };
layout(std430, binding = 4) writeonly buffer GradColour { vec4 grad_colour[]; };
layout(std430, binding = 5) writeonly buffer GradDepth { float grad_depth[]; };
layout(std430, binding = 6) readonly buffer BatchCounts { uint valid_depth_patches; uint valid_depth_positions; };
#endif

// The batch's counts are the device's (the device sampler writes them), so the scale is too.
float depth_scale() { return valid_depth_patches > 0u ? p.depth_weight / float(valid_depth_patches) : 0.0; }

void main() {
  uint per_patch = p.side * p.side;
#ifndef BACKWARD
  uint patch_index = slaim_global_index();
  if (patch_index >= p.patch_count) return;
  vec3 colour = vec3(0.0);
  for (uint k = 0; k < per_patch; ++k) colour += reduce_weights[k] * ray_colour[patch_index * per_patch + k].rgb;
  vec4 target = targets[patch_index];
  vec3 diff = colour - target.rgb;
  float depth_loss = 0.0, residual_sign_per_weight = 0.0;
  if (p.depth_reduce == SLAIM_DEPTH_REDUCE_GAUSSIAN) {
    float valid_weight = 0.0, rendered = 0.0, measured = 0.0;
    for (uint k = 0; k < per_patch; ++k) {
      vec4 cell = depth_cells[patch_index * per_patch + k];
      if (cell.z <= 0.0) continue;
      valid_weight += reduce_weights[k];
      rendered += reduce_weights[k] * cell.x;
      measured += reduce_weights[k] * cell.z;
    }
    if (valid_weight > 0.0) {
      float residual = (rendered - measured) / valid_weight;
      depth_loss = abs(residual) * depth_scale();
      residual_sign_per_weight = sign(residual) / valid_weight;
    }
  } else {
    vec4 depth = depth_cells[patch_index];
    depth_loss = (depth.z > 0.0 && target.w > 0.0) ? abs(depth.x - target.w) * depth_scale() : 0.0;
  }
  rgb_losses[patch_index] = dot(diff, diff) * p.rgb_scale;
  depth_losses[patch_index] = depth_loss;
  reduced_colour[patch_index] = vec4(colour, residual_sign_per_weight);
#else
  uint ray = slaim_global_index();
  if (ray >= p.patch_count * per_patch) return;
  uint patch_index = ray / per_patch;
  vec4 target = targets[patch_index];
  vec3 diff = reduced_colour[patch_index].rgb - target.rgb;
  grad_colour[ray] = vec4(2.0 * p.rgb_scale * reduce_weights[ray % per_patch] * diff, 0.0);
  if (p.depth_reduce == SLAIM_DEPTH_REDUCE_GAUSSIAN) {
    bool valid = depth_cells[ray].z > 0.0;
    grad_depth[ray] = valid ? reduced_colour[patch_index].w * reduce_weights[ray % per_patch] * depth_scale() : 0.0;
  } else {
    vec4 depth = depth_cells[patch_index];
    bool chosen = depth.z > 0.0 && target.w > 0.0 && floatBitsToUint(depth.y) == ray;
    float residual = depth.x - target.w;
    grad_depth[ray] = chosen && residual != 0.0 ? sign(residual) * depth_scale() : 0.0;
  }
#endif
}
