#version 450
#extension GL_GOOGLE_include_directive : require
// Loss pixels drawn on the device from the counter-based generator of frames.h, each written
// as its level-0 receptive field of rays (one per patch-major position, none shared) and its
// level-l target, after the first_patch patches of the batch that earlier draws wrote;
// loss::sample_patches_on_counter is the host reference.
#include "common.glsl"
#include "frames.h"

layout(push_constant) uniform Push { PatchSamplePush p; };
layout(std430, binding = 0) readonly buffer Level0 { vec4 level0[]; };
layout(std430, binding = 1) readonly buffer LevelL { vec4 level_l[]; };
layout(std430, binding = 2) writeonly buffer Requests { vec4 requests[]; };
layout(std430, binding = 3) writeonly buffer Targets { vec4 targets[]; };
layout(std430, binding = 4) buffer Counts { uint valid_depth_patches; uint valid_depth_positions; };

void main() {
  uint index = slaim_global_index();
  uint per_patch = p.side * p.side;
  if (index >= p.patches * per_patch) return;
  uint patch_index = index / per_patch, local = index % per_patch;
  uint x = p.x_min + slaim_counter_draw(p.seed, p.phase, 2u * patch_index) % p.x_count;
  uint y = p.y_min + slaim_counter_draw(p.seed, p.phase, 2u * patch_index + 1u) % p.y_count;
  int half_side = int(p.side / 2u);
  int u = int(p.stride * x) + int(local % p.side) - half_side;
  int v = int(p.stride * y) + int(local / p.side) - half_side;
  float depth = level0[uint(v) * p.width0 + uint(u)].w;
  requests[p.first_patch * per_patch + index] = vec4(float(u), float(v), uintBitsToFloat(p.slot), depth);
  if (depth > 0.0) atomicAdd(valid_depth_positions, 1u);
  if (local == 0u) {
    vec4 target = level_l[y * p.width_l + x];
    targets[p.first_patch + patch_index] = target;
    if (target.w > 0.0) atomicAdd(valid_depth_patches, 1u);
  }
}
