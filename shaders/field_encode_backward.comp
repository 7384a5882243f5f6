#version 450
#extension GL_GOOGLE_include_directive : require
//! variant field_encode_backward_native -DSLAIM_FLOAT_ATOMICS
//! variant field_encode_backward_cas
#ifdef SLAIM_FLOAT_ATOMICS
#extension GL_EXT_shader_atomic_float : require
#endif
// Hash-grid backward: from dL/d(features) float[n][LEVELS*FEATURES], scatter-adds
// dL/d(table) (TABLE_GRADIENTS) and writes dL/d(position) vec4[n] (POSITION_GRADIENTS).
// Each invocation walks SAMPLES consecutive samples, one level after the other. Samples along a
// ray often fall into the same cell of a level, or into a neighbouring one, so their table
// contributions are summed in registers per corner and a corner is scattered once the walk
// leaves it behind. A longer walk merges more (HashGrid::backward_walk() says how long); even
// at 64 samples the scatter is about half of this kernel's time on lavapipe. The walk keeps no
// per-sample arrays, so its loop need not unroll to keep them in registers: a sample's
// position is fetched at each level, and its position gradient, zeroed first, is summed over
// the levels in the output buffer, where only this invocation reads and writes it.
// INDEXED: item c is sample sample_index[c] (its position and position gradient sit there);
// feature gradients are dense over the items. Consecutive live samples of a ray stay
// consecutive, so the walk merges as before.
#include "common.glsl"
#include "atomic_float.glsl"
#include "field.h"
#include "field_grid.glsl"

layout(constant_id = SLAIM_FIELD_SPEC_LEVELS) const uint LEVELS = 16;
layout(constant_id = SLAIM_FIELD_SPEC_FEATURES) const uint FEATURES = 2;
layout(constant_id = SLAIM_FIELD_SPEC_TABLE_GRADIENTS) const bool TABLE_GRADIENTS = true;
layout(constant_id = SLAIM_FIELD_SPEC_POSITION_GRADIENTS) const bool POSITION_GRADIENTS = false;
layout(constant_id = SLAIM_FIELD_SPEC_ENCODE_SAMPLES) const uint SAMPLES = 4;
layout(constant_id = SLAIM_FIELD_SPEC_INDEXED) const bool INDEXED = false;

layout(push_constant) uniform Push { FieldEncodePush p; };
layout(std140, binding = 0) uniform Levels { FieldLevel levels[SLAIM_FIELD_MAX_LEVELS]; };
layout(binding = 1) uniform samplerBuffer table;
layout(std430, binding = 2) readonly buffer Count { uint count; };
layout(binding = 3) uniform samplerBuffer positions;          // one vec4 texel per sample
layout(binding = 4) uniform samplerBuffer feature_gradients;  // one texel of FEATURES floats per level
layout(std430, binding = 5) buffer TableGradients { SLAIM_ATOMIC_FLOAT table_gradients[]; };
layout(std430, binding = 6) buffer PositionGradients { vec4 position_gradients[]; };
layout(binding = 7) uniform usamplerBuffer sample_index;  // R32UI

uint sample_of(uint item) { return INDEXED ? texelFetch(sample_index, int(item)).x : item; }

void scatter_corner(uint entry, vec4 sum) {
  for (uint i = 0; i < FEATURES; ++i)
    if (sum[i] != 0.0) slaim_atomic_add(table_gradients[entry * FEATURES + i], sum[i]);
}

// A texel of fewer than four channels reads (r, g, 0, 1): the mask keeps the padding out of
// the sums and the dot products.
const vec4 FEATURE_MASK = vec4(FEATURES > 0, FEATURES > 1, FEATURES > 2, FEATURES > 3);

// The walk moves from `cell` to `next`. Corners the two cells share (all eight when the walk
// stays in its cell, four across a face, two across an edge, one across a vertex) keep their
// sums; only the corners left behind are scattered. Every step takes the same instructions
// whatever the move, so lanes walking different rays never diverge here.
void move_to_cell(uvec3 cell, uint entries[8], uvec3 next, inout vec4 sums[8]) {
  ivec3 d = ivec3(next) - ivec3(cell);
  bool adjacent = all(lessThanEqual(abs(d), ivec3(1)));
  for (uint c = 0; c < 8; ++c) {
    // Old corner c is a corner of the new cell when, on every axis the walk moved along, it sits
    // on the side moved towards.
    bvec3 towards = equal(ivec3(corner_offset(c)) * 2 - 1, d);
    bool kept = adjacent && all(bvec3(d.x == 0 || towards.x, d.y == 0 || towards.y, d.z == 0 || towards.z));
    if (!kept) scatter_corner(entries[c], sums[c]);
  }
  // Renumber the kept sums as corners of the new cell, one axis at a time: along an axis moved
  // by +1 the new cell's low corner is the old high one, by -1 the reverse.
  for (uint axis = 0; axis < 3; ++axis) {
    uint bit = 1u << axis;
    int step = d[axis];
    vec4 moved[8];
    for (uint c = 0; c < 8; ++c) {
      bool high = (c & bit) != 0;
      vec4 from_other = step == (high ? -1 : 1) ? sums[c ^ bit] : vec4(0.0);
      moved[c] = step == 0 ? sums[c] : from_other;
    }
    sums = moved;
  }
  if (!adjacent)
    for (uint c = 0; c < 8; ++c) sums[c] = vec4(0.0);
}

void main() {
  uint n = min(count, p.max_samples);
  uint first = slaim_global_index() * SAMPLES;
  if (first >= n) return;
  uint end = min(first + SAMPLES, n);
  uint texels_per_sample = p.feature_stride / FEATURES;
  uint active_levels = min(LEVELS, p.max_active_level);
  if (POSITION_GRADIENTS)
    for (uint item = first; item < end; ++item) position_gradients[sample_of(item)] = vec4(0.0);
  for (uint l = 0; l < active_levels; ++l) {
    FieldLevel level = levels[l];
    vec4 sums[8];
    for (uint c = 0; c < 8; ++c) sums[c] = vec4(0.0);
    uvec3 cell = uvec3(0);
    uint entries[8];  // of `cell`: each corner is hashed once per cell it is a corner of
    bool pending = false;
    for (uint item = first; item < end; ++item) {
      vec4 grad = texelFetch(feature_gradients, int(item * texels_per_sample + l)) * FEATURE_MASK;
      if (grad == vec4(0.0)) continue;
      uint sample_id = sample_of(item);
      uvec3 base;
      vec3 f;
      field_cell(texelFetch(positions, int(sample_id)).xyz, level, base, f);
      if (TABLE_GRADIENTS && pending) move_to_cell(cell, entries, base, sums);
      cell = base;
      pending = true;
      for (uint c = 0; c < 8; ++c) entries[c] = field_entry(level, base + corner_offset(c));
      if (TABLE_GRADIENTS) {
        for (uint c = 0; c < 8; ++c) {
          vec3 w3 = corner_weights(f, c);
          sums[c] += (w3.x * w3.y * w3.z) * grad;
        }
      }
      if (POSITION_GRADIENTS) {
        vec3 dx = position_gradients[sample_id].xyz;
        field_add_position_gradient(f, entries, level, table, grad, dx);
        position_gradients[sample_id] = vec4(dx, 0.0);
      }
    }
    if (TABLE_GRADIENTS && pending)
      for (uint c = 0; c < 8; ++c) scatter_corner(entries[c], sums[c]);
  }
}
