#version 450
#extension GL_GOOGLE_include_directive : require
// Cells that a keyframe's frustum covers for the first time start occupied (v = value), so
// that rays sample them until the field's density says they are empty.
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { OccupancyCellPush p; };
layout(std430, binding = 0) buffer Thickness { uint thickness[]; };
layout(std430, binding = 1) readonly buffer NewlySeen { uint newly_seen[]; };

void main() {
  uint cell = slaim_global_index();
  if (cell >= p.cell_count) return;
  if (((newly_seen[cell >> 5] >> (cell & 31u)) & 1u) == 0u) return;
  thickness[cell] = floatBitsToUint(max(uintBitsToFloat(thickness[cell]), p.value));
}
