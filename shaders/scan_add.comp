#version 450
#extension GL_GOOGLE_include_directive : require
// Adds each block's scanned total to its elements: the second half of a multi-block scan.
#include "common.glsl"
#include "primitives.h"

layout(push_constant) uniform Push { ScanPush p; };
layout(std430, binding = 0) buffer Output { uint scanned[]; };
layout(std430, binding = 1) readonly buffer Totals { uint block_offsets[]; };

const uint kPerThread = 4;

void main() {
  uint group = slaim_group_index();
  uint base = (group * gl_WorkGroupSize.x + gl_LocalInvocationID.x) * kPerThread;
  uint offset = block_offsets[group];
  for (uint k = 0; k < kPerThread; ++k)
    if (base + k < p.count) scanned[base + k] += offset;
}
