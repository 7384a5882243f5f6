#version 450
#extension GL_GOOGLE_include_directive : require
// The coarse level: one bit per block^3 fine cells, set when any of them is occupied, so the
// marcher crosses large empty regions in one step. The block's x-run of fine cells starts at a
// multiple of 8 and so lies inside one 32-bit word.
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { OccupancyCoarsePush p; };
layout(std430, binding = 0) readonly buffer Fine { uint fine[]; };
layout(std430, binding = 1) writeonly buffer Coarse { uint coarse[]; };

void main() {
  uint word = slaim_global_index();
  if (word >= p.coarse_word_count) return;
  uint r = p.resolution, cr = p.resolution / p.block;
  uint run = (1u << p.block) - 1u;
  uint out_bits = 0u;
  for (uint b = 0; b < 32u; ++b) {
    uint cell = 32u * word + b;
    if (cell >= cr * cr * cr) break;
    uint cx = cell % cr, cy = (cell / cr) % cr, cz = cell / (cr * cr);
    bool any = false;
    for (uint z = cz * p.block; z < (cz + 1u) * p.block && !any; ++z)
      for (uint y = cy * p.block; y < (cy + 1u) * p.block; ++y) {
        uint first = (z * r + y) * r + cx * p.block;
        if (((fine[first >> 5] >> (first & 31u)) & run) != 0u) {
          any = true;
          break;
        }
      }
    if (any) out_bits |= 1u << b;
  }
  coarse[word] = out_bits;
}
