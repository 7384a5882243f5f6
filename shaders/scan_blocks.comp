#version 450
#extension GL_GOOGLE_include_directive : require
// Exclusive prefix sum of uint32 within blocks of 4 * workgroup size elements; each block's
// total goes to `totals` so that a second level can offset the blocks.
#include "common.glsl"
#include "primitives.h"

layout(push_constant) uniform Push { ScanPush p; };
layout(std430, binding = 0) readonly buffer Input { uint values[]; };
layout(std430, binding = 1) writeonly buffer Output { uint scanned[]; };
layout(std430, binding = 2) writeonly buffer Totals { uint totals[]; };

const uint kPerThread = 4;
shared uint sums[2][gl_WorkGroupSize.x];

void main() {
  uint group = slaim_group_index();
  uint local = gl_LocalInvocationID.x;
  uint base = (group * gl_WorkGroupSize.x + local) * kPerThread;
  uint v[kPerThread];
  uint running = 0;
  for (uint k = 0; k < kPerThread; ++k) {
    uint i = base + k;
    v[k] = i < p.count ? values[i] : 0u;
    running += v[k];
  }
  uint side = 0;
  sums[side][local] = running;
  barrier();
  for (uint offset = 1; offset < gl_WorkGroupSize.x; offset *= 2) {
    uint s = sums[side][local];
    if (local >= offset) s += sums[side][local - offset];
    sums[1 - side][local] = s;
    side = 1 - side;
    barrier();
  }
  uint inclusive = sums[side][local];
  uint prefix = inclusive - running;
  for (uint k = 0; k < kPerThread; ++k) {
    uint i = base + k;
    if (i < p.count) scanned[i] = prefix;
    prefix += v[k];
  }
  if (local == gl_WorkGroupSize.x - 1) totals[group] = inclusive;
}
