#version 450
#extension GL_GOOGLE_include_directive : require
// Loss pixels drawn on the device from the counter-based generator of frames.h in tiles of
// adjacent level-l pixels, each tile written as the level-0 rays its receptive fields cover
// (a tile of one pixel: its field, one ray per patch-major position) and its pixels' level-l
// targets, after the first_tile tiles of the batch that earlier draws wrote (lone rays stratified:
// frames.h);
// loss::sample_patches_on_counter is the host reference.
#include "common.glsl"
#include "frames.h"

layout(push_constant) uniform Push { PatchSamplePush p; };
layout(std430, binding = 0) readonly buffer Level0 { vec4 level0[]; };
layout(std430, binding = 1) readonly buffer LevelL { vec4 level_l[]; };
layout(std430, binding = 2) writeonly buffer Requests { vec4 requests[]; };
layout(std430, binding = 3) writeonly buffer Targets { vec4 targets[]; };
layout(std430, binding = 4) buffer Counts { uint valid_depth_patches; uint valid_depth_positions; };
layout(std430, binding = 5) writeonly buffer Multiplicity { uint multiplicity[]; };

// The tile's loss pixels whose fields cover ray coordinate r along one axis.
uint covering(uint r) {
  return slaim_tile_last_covering(r, p.tile, p.stride) + 1u - slaim_tile_first_covering(r, p.side, p.stride);
}

void main() {
  uint index = slaim_global_index();
  uint per_tile = p.ray_side * p.ray_side;
  if (index >= p.tiles * per_tile) return;
  uint tile_index = index / per_tile, local = index % per_tile;
  uint x = p.x_min + slaim_stratified_offset(tile_index, p.tiles, p.cells_x, p.cells_y, 0u,
                                             slaim_counter_draw(p.seed, p.phase, 2u * tile_index), p.x_count);
  uint y = p.y_min + slaim_stratified_offset(tile_index, p.tiles, p.cells_x, p.cells_y, 1u,
                                             slaim_counter_draw(p.seed, p.phase, 2u * tile_index + 1u), p.y_count);
  int half_side = int(p.side / 2u);
  uint rx = local % p.ray_side, ry = local / p.ray_side;
  int u = int(p.stride * x) + int(rx) - half_side;
  int v = int(p.stride * y) + int(ry) - half_side;
  float depth = level0[uint(v) * p.width0 + uint(u)].w;
  uint ray = p.first_tile * per_tile + index;
  uint uses = covering(rx) * covering(ry);
  requests[ray] = vec4(float(u), float(v), uintBitsToFloat(p.slot), depth);
  multiplicity[ray] = uses;
  if (depth > 0.0) atomicAdd(valid_depth_positions, uses);
  uint per_tile_patches = p.tile * p.tile;
  if (local < per_tile_patches) {
    vec4 target = level_l[(y + local / p.tile) * p.width_l + x + local % p.tile];
    targets[(p.first_tile + tile_index) * per_tile_patches + local] = target;
    if (target.w > 0.0) atomicAdd(valid_depth_patches, 1u);
  }
}
