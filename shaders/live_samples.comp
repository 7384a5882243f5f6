#version 450
#extension GL_GOOGLE_include_directive : require
// The compacted list of live samples, per ray: entry live_offsets[ray] + k names sample
// offsets[ray] + k for k < live_counts[ray]. The field's backward pass runs over this list, so
// samples past the compositing's early stop, whose gradients are exactly zero, cost nothing.
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { LiveSamplesPush p; };
layout(std430, binding = 0) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 1) readonly buffer LiveCounts { uint live_counts[]; };
layout(std430, binding = 2) readonly buffer LiveOffsets { uint live_offsets[]; };
layout(std430, binding = 3) writeonly buffer LiveIndex { uint live_index[]; };

void main() {
  uint ray = slaim_global_index();
  if (ray >= p.ray_count) return;
  uint first = offsets[ray], out_first = live_offsets[ray];
  for (uint k = 0; k < live_counts[ray]; ++k) live_index[out_first + k] = first + k;
}
