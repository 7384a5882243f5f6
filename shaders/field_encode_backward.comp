#version 450
#extension GL_GOOGLE_include_directive : require
//! variant field_encode_backward_native -DSLAIM_FLOAT_ATOMICS
//! variant field_encode_backward_cas
#ifdef SLAIM_FLOAT_ATOMICS
#extension GL_EXT_shader_atomic_float : require
#endif
// Hash-grid backward: from dL/d(features) float[n][LEVELS*FEATURES], scatter-adds
// dL/d(table) (TABLE_GRADIENTS) and writes dL/d(position) vec4[n] (POSITION_GRADIENTS).
// Each invocation walks SAMPLES consecutive samples. Samples along a ray often fall into the
// same cell of a level, or into the neighbour across one face, so their table contributions
// are summed in registers per corner and scattered once a corner is left behind: the atomics
// dominate this kernel.
#include "common.glsl"
#include "atomic_float.glsl"
#include "field.h"
#include "field_grid.glsl"

layout(constant_id = SLAIM_FIELD_SPEC_LEVELS) const uint LEVELS = 16;
layout(constant_id = SLAIM_FIELD_SPEC_FEATURES) const uint FEATURES = 2;
layout(constant_id = SLAIM_FIELD_SPEC_TABLE_GRADIENTS) const bool TABLE_GRADIENTS = true;
layout(constant_id = SLAIM_FIELD_SPEC_POSITION_GRADIENTS) const bool POSITION_GRADIENTS = false;
layout(constant_id = SLAIM_FIELD_SPEC_ENCODE_SAMPLES) const uint SAMPLES = 4;

layout(push_constant) uniform Push { FieldEncodePush p; };
layout(std140, binding = 0) uniform Levels { FieldLevel levels[SLAIM_FIELD_MAX_LEVELS]; };
layout(binding = 1) uniform samplerBuffer table;
layout(std430, binding = 2) readonly buffer Count { uint count; };
layout(binding = 3) uniform samplerBuffer positions;          // one vec4 texel per sample
layout(binding = 4) uniform samplerBuffer feature_gradients;  // one texel of FEATURES floats per level
layout(std430, binding = 5) buffer TableGradients { SLAIM_ATOMIC_FLOAT table_gradients[]; };
layout(std430, binding = 6) writeonly buffer PositionGradients { vec4 position_gradients[]; };

uvec3 corner_offset(uint c) { return uvec3(c & 1u, (c >> 1) & 1u, (c >> 2) & 1u); }

vec3 corner_weights(vec3 f, uint c) { return mix(vec3(1.0) - f, f, bvec3(corner_offset(c))); }

void scatter_corner(FieldLevel level, uvec3 base, uint c, vec4 sum) {
  uint entry = field_entry(level, base + corner_offset(c));
  for (uint i = 0; i < FEATURES; ++i)
    if (sum[i] != 0.0) slaim_atomic_add(table_gradients[entry * FEATURES + i], sum[i]);
}

// The walk moves from `cell` to `next`. Where it steps to a neighbour across one face (as a
// ray does at fine levels), the four corners of that face belong to both cells: their sums
// carry over and only the other four are scattered, which halves the atomics there.
void move_to_cell(FieldLevel level, uvec3 cell, uvec3 next, inout vec4 sums[8]) {
  ivec3 d = ivec3(next) - ivec3(cell);
  if (abs(d.x) + abs(d.y) + abs(d.z) != 1) {
    for (uint c = 0; c < 8; ++c) {
      scatter_corner(level, cell, c, sums[c]);
      sums[c] = vec4(0.0);
    }
    return;
  }
  uint bit = d.x != 0 ? 1u : d.y != 0 ? 2u : 4u;
  bool forward = d.x + d.y + d.z > 0;
  vec4 carried[8];
  for (uint c = 0; c < 8; ++c) {
    // Corner c of the old cell lies on the shared face when it sits on the side moved towards.
    bool on_shared_face = ((c & bit) != 0) == forward;
    if (!on_shared_face) scatter_corner(level, cell, c, sums[c]);
    // Corner c of the new cell lies on the shared face when it sits on the side moved from;
    // there it is the old cell's corner c ^ bit.
    bool new_on_shared_face = ((c & bit) != 0) != forward;
    carried[c] = vec4(0.0);
    if (new_on_shared_face) carried[c] = bit == 1u ? sums[c ^ 1u] : bit == 2u ? sums[c ^ 2u] : sums[c ^ 4u];
  }
  sums = carried;
}

void main() {
  uint n = min(count, p.max_samples);
  uint first = slaim_global_index() * SAMPLES;
  if (first >= n) return;
  uint samples = min(SAMPLES, n - first);
  uint texels_per_sample = p.feature_stride / FEATURES;
  vec3 x[SAMPLES], dx[SAMPLES];
  for (uint k = 0; k < SAMPLES; ++k) {
    x[k] = texelFetch(positions, int(min(first + k, n - 1))).xyz;
    dx[k] = vec3(0.0);
  }
  uint active_levels = min(LEVELS, p.max_active_level);
  for (uint l = 0; l < active_levels; ++l) {
    FieldLevel level = levels[l];
    vec4 sums[8];
    for (uint c = 0; c < 8; ++c) sums[c] = vec4(0.0);
    uvec3 cell = uvec3(0);
    bool pending = false;
    for (uint k = 0; k < samples; ++k) {
      vec4 grad = texelFetch(feature_gradients, int((first + k) * texels_per_sample + l));
      if (grad == vec4(0.0)) continue;
      uvec3 base;
      vec3 f;
      field_cell(x[k], level, base, f);
      if (TABLE_GRADIENTS) {
        if (pending && base != cell) move_to_cell(level, cell, base, sums);
        cell = base;
        pending = true;
        for (uint c = 0; c < 8; ++c) {
          vec3 w3 = corner_weights(f, c);
          sums[c] += (w3.x * w3.y * w3.z) * grad;
        }
      }
      if (POSITION_GRADIENTS) {
        for (uint c = 0; c < 8; ++c) {
          uvec3 corner_bits = corner_offset(c);
          vec3 w3 = corner_weights(f, c);
          float dot_grad = dot(texelFetch(table, int(field_entry(level, base + corner_bits))), grad);
          // d w / d f_d: the other two weights, signed by which side of the cell the corner is on.
          vec3 sign_d = mix(vec3(-1.0), vec3(1.0), bvec3(corner_bits));
          dx[k] += dot_grad * level.scale * sign_d * vec3(w3.y * w3.z, w3.x * w3.z, w3.x * w3.y);
        }
      }
    }
    if (TABLE_GRADIENTS && pending)
      for (uint c = 0; c < 8; ++c) scatter_corner(level, cell, c, sums[c]);
  }
  if (POSITION_GRADIENTS)
    for (uint k = 0; k < samples; ++k) position_gradients[first + k] = vec4(dx[k], 0.0);
}
