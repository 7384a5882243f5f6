#version 450
#extension GL_GOOGLE_include_directive : require
// Keeps the lowest loss of a phase and what it was evaluated at: when a slot's total is below
// the one kept (or on reset), it is kept with a copy of the source floats (a pose offset, say).
// One invocation: a handful of floats, at one point of the recording.
#include "common.glsl"
#include "loss.h"

layout(push_constant) uniform Push { KeepLowestPush p; };
layout(std430, binding = 0) readonly buffer Sums { float sums[]; };
layout(std430, binding = 1) readonly buffer Source { float source[]; };
layout(std430, binding = 2) buffer Kept { float kept[]; };

void main() {
  if (slaim_global_index() != 0u) return;
  float total = sums[p.first] + sums[p.first + p.stride] + sums[p.first + 2u * p.stride];
  // A non-finite total is never kept over a finite one, and a finite one always replaces it.
  bool lower = !isnan(total) && !isinf(total) && (isnan(kept[0]) || isinf(kept[0]) || total < kept[0]);
  if (p.reset == 0u && !lower) return;
  kept[0] = total;
  for (uint i = 0u; i < p.count; ++i) kept[1u + i] = source[i];
}
