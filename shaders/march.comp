#version 450
#extension GL_GOOGLE_include_directive : require
//! variant march_count -DCOUNT_ONLY
//! variant march_write
// Fixed steps along each ray, keeping samples in occupied cells, at most max_samples per ray.
// With fine steps, the ray is split into segments: coarse steps, fine steps within the band
// around the measured depth, coarse steps; each segment starts half a step in. The count pass
// and the write pass walk identically, so the write pass fills exactly the slots that the
// prefix scan of the counts reserved. Empty coarse cells are crossed in one jump that lands
// on the same step the fine walk would reach first outside them, so the samples do not change.
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { MarchPush p; };
layout(std430, binding = 0) readonly buffer Rays { vec4 rays[]; };
layout(std430, binding = 1) readonly buffer Occupancy { uint occupancy_bits[]; };
layout(std430, binding = 2) readonly buffer Coarse { uint coarse_bits[]; };
layout(std430, binding = 3) readonly buffer Requests { vec4 requests[]; };
#ifdef COUNT_ONLY
layout(std430, binding = 4) writeonly buffer Counts { uint counts[]; };
#else
layout(std430, binding = 4) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 5) writeonly buffer Samples { vec4 samples[]; };
layout(std430, binding = 6) writeonly buffer SampleDt { float sample_dt[]; };
#endif

// Far more than float rounding of unit-cube positions (about 1e-7), far less than a cell.
const float kFaceMargin = 1e-5;

bool bit_set(uint index, bool coarse) {
  uint word = coarse ? coarse_bits[index >> 5] : occupancy_bits[index >> 5];
  return ((word >> (index & 31u)) & 1u) != 0u;
}

uvec3 cell_of(vec3 unit, uint resolution) {
  return uvec3(clamp(unit * float(resolution), vec3(0.0), vec3(float(resolution) - 1.0)));
}

vec3 o, d;
uint n;
#ifndef COUNT_ONLY
uint base;
#endif

// The last depth at which the ray is still inside the coarse cell shrunk by kFaceMargin, or
// -1 when the point at depth z is not inside that shrunk cell (then nothing is skipped).
float coarse_exit(uvec3 coarse, float z) {
  float cell = float(p.coarse_block) / float(p.grid_resolution);
  vec3 lo = vec3(coarse) * cell + kFaceMargin, hi = vec3(coarse + 1u) * cell - kFaceMargin;
  float enter = -3.4e38, leave = 3.4e38;
  for (int axis = 0; axis < 3; ++axis) {
    if (abs(d[axis]) < 1e-12) {
      if (o[axis] < lo[axis] || o[axis] > hi[axis]) return -1.0;
      continue;
    }
    float a = (lo[axis] - o[axis]) / d[axis], b = (hi[axis] - o[axis]) / d[axis];
    enter = max(enter, min(a, b));
    leave = min(leave, max(a, b));
  }
  return enter <= z && z <= leave ? leave : -1.0;
}

void walk(float z_begin, float z_end, float dt) {
  if (!(z_end > z_begin)) return;
  float dz = dt / length(d);
  // Steps whose sample lies before z_end, so that neighbouring segments do not overlap.
  uint steps = uint(max(ceil((z_end - z_begin) / dz - 0.5), 0.0));
  for (uint k = 0; k < steps && n < p.max_samples;) {
    float z = z_begin + (float(k) + 0.5) * dz;
    vec3 x = o + z * d;
    uvec3 c = cell_of(x, p.grid_resolution);
    if (p.coarse_block != 0u) {
      uint cr = p.grid_resolution / p.coarse_block;
      uvec3 coarse = c / p.coarse_block;
      if (!bit_set((coarse.z * cr + coarse.y) * cr + coarse.x, true)) {
        float leave = coarse_exit(coarse, z);
        // Steps up to one step before the exit lie well inside the empty cell.
        float last = min(floor((leave - dz - z_begin) / dz - 0.5), float(steps));
        k = last >= float(k + 1u) ? uint(last) + 1u : k + 1u;
        continue;
      }
    }
    uint r = p.grid_resolution;
    if (bit_set((c.z * r + c.y) * r + c.x, false)) {
#ifndef COUNT_ONLY
      samples[base + n] = vec4(x, z);
      sample_dt[base + n] = dt;
#endif
      ++n;
    }
    ++k;
  }
}

void main() {
  uint ray = slaim_global_index();
  if (ray >= p.ray_count) return;
  vec4 a = rays[2 * ray], b = rays[2 * ray + 1];
  o = a.xyz;
  d = b.xyz;
  float z0 = a.w, z1 = b.w;
  n = 0;
#ifndef COUNT_ONLY
  base = offsets[ray];
#endif
  float measured = requests[ray].w;
  if (p.fine_step > 0.0 && p.fine_band > 0.0 && measured > 0.0) {
    float f0 = measured - p.fine_band, f1 = measured + p.fine_band;
    walk(z0, min(z1, f0), p.step);
    walk(max(z0, f0), min(z1, f1), p.fine_step);
    walk(max(z0, f1), z1, p.step);
  } else {
    walk(z0, z1, p.step);
  }
#ifdef COUNT_ONLY
  counts[ray] = n;
#endif
}
