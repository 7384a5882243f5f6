#version 450
#extension GL_GOOGLE_include_directive : require
// v = max(v, sigma dt) in the cell of each sample of the last iteration. The bits of
// non-negative floats order like the floats, so atomicMax on uint is an exact float max.
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { OccupancyScatterPush p; };
layout(std430, binding = 0) readonly buffer Samples { vec4 samples[]; };
layout(std430, binding = 1) readonly buffer Density { float density[]; };
layout(std430, binding = 2) readonly buffer SampleDt { float sample_dt[]; };
layout(std430, binding = 3) readonly buffer SampleCount { uint sample_count; };
layout(std430, binding = 4) buffer Thickness { uint thickness[]; };

void main() {
  uint k = slaim_global_index();
  if (k >= sample_count) return;
  uint r = p.resolution;
  uvec3 c = uvec3(clamp(samples[k].xyz * float(r), vec3(0.0), vec3(float(r) - 1.0)));
  float value = density[k] * sample_dt[k];
  // NaN and negative values (never from an exp density) must not poison the ordering.
  if (!(value > 0.0)) return;
  atomicMax(thickness[(c.z * r + c.y) * r + c.x], floatBitsToUint(value));
}
