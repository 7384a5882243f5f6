#version 450
#extension GL_GOOGLE_include_directive : require
// Volume rendering of each ray's samples: alpha = 1 - exp(-sigma dt) with each sample's own dt,
// w = alpha T; colour and depth are the w-weighted sums; stops once T falls below the floor.
// The samples before the stop, a prefix of each ray's, are the only ones with a gradient: their
// count goes to live_counts, from which the backward pass is compacted (live_samples.comp).
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { CompositePush p; };
layout(std430, binding = 0) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 1) readonly buffer Density { float density[]; };
layout(std430, binding = 2) readonly buffer Colour { vec4 rgb[]; };
layout(std430, binding = 3) readonly buffer Samples { vec4 samples[]; };
layout(std430, binding = 4) writeonly buffer Weights { float weights[]; };
layout(std430, binding = 5) writeonly buffer RayColour { vec4 ray_colour[]; };
layout(std430, binding = 6) readonly buffer Requests { vec4 requests[]; };
layout(std430, binding = 7) writeonly buffer DepthCells { vec4 depth_cells[]; };
layout(std430, binding = 8) readonly buffer SampleDt { float sample_dt[]; };
layout(std430, binding = 9) writeonly buffer LiveCounts { uint live_counts[]; };

void main() {
  uint ray = slaim_global_index();
  if (ray >= p.ray_count) return;
  uint begin = offsets[ray], end = offsets[ray + 1];
  float transmittance = 1.0;
  vec3 colour = vec3(0.0);
  float depth = 0.0;
  uint used = 0;
  for (uint k = begin; k < end; ++k) {
    if (transmittance < p.transmittance_floor) {
      weights[k] = 0.0;
      continue;
    }
    float keep = exp(-density[k] * sample_dt[k]);
    float w = (1.0 - keep) * transmittance;
    weights[k] = w;
    colour += w * rgb[k].rgb;
    depth += w * samples[k].w;
    transmittance *= keep;
    ++used;
  }
  ray_colour[ray] = vec4(colour, 1.0 - transmittance);
  float measured = max(requests[ray].w, 0.0);
  depth_cells[ray] = vec4(depth, uintBitsToFloat(ray), measured, float(used));
  live_counts[ray] = used;
}
