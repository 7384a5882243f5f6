#version 450
#extension GL_GOOGLE_include_directive : require
// Every cell's optical thickness decays before the new samples' maxima are scattered in.
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { OccupancyCellPush p; };
layout(std430, binding = 0) buffer Thickness { float thickness[]; };

void main() {
  uint cell = slaim_global_index();
  if (cell >= p.cell_count) return;
  thickness[cell] *= p.value;
}
