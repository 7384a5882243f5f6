#version 450
#extension GL_GOOGLE_include_directive : require
// Sum of floats in a fixed order: each workgroup sums one contiguous chunk, thread-strided,
// then a shared-memory tree. No atomics, so the result is the same bits on every run.
#include "common.glsl"
#include "primitives.h"

layout(push_constant) uniform Push { ReduceSumPush p; };
layout(std430, binding = 0) readonly buffer Input { float values[]; };
layout(std430, binding = 1) writeonly buffer Output { float partial[]; };

shared float tree[gl_WorkGroupSize.x];

void main() {
  uint group = slaim_group_index();
  uint begin = group * p.items_per_group;
  uint end = min(begin + p.items_per_group, p.count);
  float sum = 0.0;
  for (uint i = begin + gl_LocalInvocationID.x; i < end; i += gl_WorkGroupSize.x) sum += values[i];
  tree[gl_LocalInvocationID.x] = sum;
  barrier();
  for (uint stride = gl_WorkGroupSize.x / 2; stride > 0; stride /= 2) {
    if (gl_LocalInvocationID.x < stride) tree[gl_LocalInvocationID.x] += tree[gl_LocalInvocationID.x + stride];
    barrier();
  }
  if (gl_LocalInvocationID.x == 0) partial[group] = tree[0];
}
