#version 450
#extension GL_GOOGLE_include_directive : require
//! variant march_count -DCOUNT_ONLY
//! variant march_write
// Steps along each ray, keeping samples in occupied cells, at most max_samples per ray. A step
// covers the interval [s, s + dz) of depth and its sample sits at the interval's middle; steps
// are fixed, or with a cone angle grow with the distance from the camera (dt = clamp(t *
// cone_angle, step, max_step), t the unit-cube distance at the interval's start). With guided
// samples the ray is split into segments: steps up to the band around the measured depth,
// guided_samples evenly spaced samples across the band, steps after it; each segment starts at
// its own beginning. The samples of the band are reserved out of max_samples before the first
// segment walks, so a ray that meets occupied cells early still reaches its measured depth.
// The count pass and the write pass walk identically, so the write pass fills exactly the slots
// that the prefix scan of the counts reserved. Empty coarse cells are crossed without reading
// the occupancy of their steps (fixed steps: in one jump that lands on the same step the plain
// walk would reach first outside them), so the samples do not change.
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
float d_length;  // unit-cube length per metre of depth along the camera axis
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

// Whether the coarse cell of x is empty; then `leave` is its exit depth (or -1, see coarse_exit).
bool in_empty_coarse_cell(vec3 x, float z, out float leave) {
  leave = -1.0;
  if (p.coarse_block == 0u) return false;
  uint cr = p.grid_resolution / p.coarse_block;
  uvec3 coarse = cell_of(x, p.grid_resolution) / p.coarse_block;
  if (bit_set((coarse.z * cr + coarse.y) * cr + coarse.x, true)) return false;
  leave = coarse_exit(coarse, z);
  return true;
}

void keep_if_occupied(vec3 x, float z, float dt) {
  uvec3 c = cell_of(x, p.grid_resolution);
  uint r = p.grid_resolution;
  if (bit_set((c.z * r + c.y) * r + c.x, false)) {
#ifndef COUNT_ONLY
    samples[base + n] = vec4(x, z);
    sample_dt[base + n] = dt;
#endif
    ++n;
  }
}

void walk_fixed(float z_begin, float z_end, float dt, uint budget) {
  float dz = dt / d_length;
  // Steps whose sample lies before z_end, so that neighbouring segments do not overlap.
  uint steps = uint(max(ceil((z_end - z_begin) / dz - 0.5), 0.0));
  for (uint k = 0; k < steps && n < budget;) {
    float z = z_begin + (float(k) + 0.5) * dz;
    vec3 x = o + z * d;
    float leave;
    if (in_empty_coarse_cell(x, z, leave)) {
      // Steps up to one step before the exit lie well inside the empty cell.
      float last = min(floor((leave - dz - z_begin) / dz - 0.5), float(steps));
      k = last >= float(k + 1u) ? uint(last) + 1u : k + 1u;
      continue;
    }
    keep_if_occupied(x, z, dt);
    ++k;
  }
}

float cone_dt(float s) { return clamp(s * d_length * p.cone_angle, p.step, p.max_step); }

void walk_cone(float z_begin, float z_end, uint budget) {
  float s = z_begin;
  while (n < budget) {
    float dt = cone_dt(s), dz = dt / d_length, z = s + 0.5 * dz;
    if (!(z < z_end)) return;
    vec3 x = o + z * d;
    float leave;
    if (in_empty_coarse_cell(x, z, leave)) {
      // The same intervals as the plain walk, without reading occupancy, while their samples
      // stay inside the empty cell.
      do {
        s += dz;
        dt = cone_dt(s);
        dz = dt / d_length;
        z = s + 0.5 * dz;
      } while (z <= leave && z < z_end);
      continue;
    }
    keep_if_occupied(x, z, dt);
    s += dz;
  }
}

void walk(float z_begin, float z_end, uint budget) {
  if (!(z_end > z_begin)) return;
  if (p.cone_angle > 0.0) walk_cone(z_begin, z_end, budget);
  else walk_fixed(z_begin, z_end, p.step, budget);
}

// guided_samples evenly spaced over [band_begin, band_end), those inside [z0, z1).
uint first_guided(float band_begin, float dz, float z0) {
  return uint(clamp(ceil((z0 - band_begin) / dz - 0.5), 0.0, float(p.guided_samples)));
}

void main() {
  uint ray = slaim_global_index();
  if (ray >= p.ray_count) return;
  vec4 a = rays[2 * ray], b = rays[2 * ray + 1];
  o = a.xyz;
  d = b.xyz;
  d_length = length(d);
  float z0 = a.w, z1 = b.w;
  n = 0;
#ifndef COUNT_ONLY
  base = offsets[ray];
#endif
  float measured = requests[ray].w;
  if (p.guided_samples > 0u && p.fine_band > 0.0 && measured > 0.0 && z1 > z0) {
    float f0 = measured - p.fine_band, f1 = measured + p.fine_band;
    float dz = (f1 - f0) / float(p.guided_samples);
    uint k0 = first_guided(f0, dz, z0), k1 = first_guided(f0, dz, z1);
    uint reserved = min(k1 - min(k0, k1), p.max_samples);
    walk(z0, min(z1, f0), p.max_samples - reserved);
    for (uint k = k0; k < k1 && n < p.max_samples; ++k) {
      float z = f0 + (float(k) + 0.5) * dz;
      keep_if_occupied(o + z * d, z, dz * d_length);
    }
    walk(max(z0, f1), z1, p.max_samples);
  } else {
    walk(z0, z1, p.max_samples);
  }
#ifdef COUNT_ONLY
  counts[ray] = n;
#endif
}
