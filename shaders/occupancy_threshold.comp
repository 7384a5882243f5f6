#version 450
#extension GL_GOOGLE_include_directive : require
// Occupied where v > min(cap, mean v) inside the seen mask, or where a keyframe's depth
// forces it; the mean comes from a device-side sum, so nothing is read back.
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { OccupancyThresholdPush p; };
layout(std430, binding = 0) readonly buffer Thickness { float thickness[]; };
layout(std430, binding = 1) readonly buffer Sum { float thickness_sum; };
layout(std430, binding = 2) readonly buffer Forced { uint forced[]; };
layout(std430, binding = 3) readonly buffer Seen { uint seen[]; };
layout(std430, binding = 4) writeonly buffer Bits { uint bits[]; };

void main() {
  uint word = slaim_global_index();
  if (word >= p.word_count) return;
  float threshold = min(p.threshold_cap, thickness_sum * p.inverse_cell_count);
  uint dense = 0u;
  for (uint b = 0; b < 32u; ++b)
    if (thickness[32u * word + b] > threshold) dense |= 1u << b;
  bits[word] = (dense & seen[word]) | forced[word];
}
