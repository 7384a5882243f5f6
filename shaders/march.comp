#version 450
#extension GL_GOOGLE_include_directive : require
//! variant march_count -DCOUNT_ONLY
//! variant march_write
// Fixed steps along each ray, keeping samples in occupied cells, at most max_samples per ray.
// The count pass and the write pass walk identically, so the write pass fills exactly the
// slots that the prefix scan of the counts reserved.
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { MarchPush p; };
layout(std430, binding = 0) readonly buffer Rays { vec4 rays[]; };
layout(std430, binding = 1) readonly buffer Occupancy { uint occupancy_bits[]; };
#ifdef COUNT_ONLY
layout(std430, binding = 2) writeonly buffer Counts { uint counts[]; };
#else
layout(std430, binding = 2) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 3) writeonly buffer Samples { vec4 samples[]; };
#endif

bool occupied(uint cell) { return ((occupancy_bits[cell >> 5] >> (cell & 31u)) & 1u) != 0u; }

uint cell_of(vec3 unit, uint resolution) {
  uvec3 c = uvec3(clamp(unit * float(resolution), vec3(0.0), vec3(float(resolution) - 1.0)));
  return (c.z * resolution + c.y) * resolution + c.x;
}

void main() {
  uint ray = slaim_global_index();
  if (ray >= p.ray_count) return;
  vec4 a = rays[2 * ray], b = rays[2 * ray + 1];
  vec3 o = a.xyz, d = b.xyz;
  float z0 = a.w, z1 = b.w;
  float dz = p.step / length(d);
  uint n = 0;
#ifndef COUNT_ONLY
  uint base = offsets[ray];
#endif
  if (z1 > z0) {
    uint steps = uint(ceil((z1 - z0) / dz));
    for (uint k = 0; k < steps && n < p.max_samples; ++k) {
      float z = z0 + (float(k) + 0.5) * dz;
      vec3 x = o + z * d;
      if (!occupied(cell_of(x, p.grid_resolution))) continue;
#ifndef COUNT_ONLY
      samples[base + n] = vec4(x, z);
#endif
      ++n;
    }
  }
#ifdef COUNT_ONLY
  counts[ray] = n;
#endif
}
