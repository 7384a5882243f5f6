#version 450
#extension GL_GOOGLE_include_directive : require
//! variant field_encode_backward_native -DSLAIM_FLOAT_ATOMICS
//! variant field_encode_backward_cas
#ifdef SLAIM_FLOAT_ATOMICS
#extension GL_EXT_shader_atomic_float : require
#endif
// Hash-grid backward: from dL/d(features) float[n][LEVELS*FEATURES], scatter-adds
// dL/d(table) (TABLE_GRADIENTS) and writes dL/d(position) vec4[n] (POSITION_GRADIENTS).
#include "common.glsl"
#include "atomic_float.glsl"
#include "field.h"
#include "field_grid.glsl"

layout(constant_id = 1) const uint LEVELS = 16;
layout(constant_id = 2) const uint FEATURES = 2;
layout(constant_id = 3) const bool TABLE_GRADIENTS = true;
layout(constant_id = 4) const bool POSITION_GRADIENTS = false;

layout(push_constant) uniform Push { FieldEncodePush p; };
layout(std140, binding = 0) uniform Levels { FieldLevel levels[SLAIM_FIELD_MAX_LEVELS]; };
layout(binding = 1) uniform samplerBuffer table;
layout(std430, binding = 2) readonly buffer Count { uint count; };
layout(std430, binding = 3) readonly buffer Positions { vec4 positions[]; };
layout(std430, binding = 4) readonly buffer FeatureGradients { float feature_gradients[]; };
layout(std430, binding = 5) buffer TableGradients { SLAIM_ATOMIC_FLOAT table_gradients[]; };
layout(std430, binding = 6) writeonly buffer PositionGradients { vec4 position_gradients[]; };

void main() {
  uint s = slaim_global_index();
  if (s >= min(count, p.max_samples)) return;
  vec3 x = positions[s].xyz;
  uint in_base = s * p.feature_stride;
  vec3 dx = vec3(0.0);
  uint active_levels = min(LEVELS, p.max_active_level);
  for (uint l = 0; l < active_levels; ++l) {
    FieldLevel level = levels[l];
    vec4 grad = vec4(0.0);
    for (uint i = 0; i < FEATURES; ++i) grad[i] = feature_gradients[in_base + l * FEATURES + i];
    if (grad == vec4(0.0)) continue;
    uvec3 base;
    vec3 f;
    field_cell(x, level, base, f);
    vec3 g = vec3(1.0) - f;
    for (uint c = 0; c < 8; ++c) {
      uvec3 corner_bits = uvec3(c & 1u, (c >> 1) & 1u, (c >> 2) & 1u);
      bvec3 upper = bvec3(corner_bits);
      vec3 w3 = mix(g, f, upper);
      uint entry = field_entry(level, base + corner_bits);
      if (TABLE_GRADIENTS) {
        float w = w3.x * w3.y * w3.z;
        for (uint i = 0; i < FEATURES; ++i) {
          float v = w * grad[i];
          if (v != 0.0) slaim_atomic_add(table_gradients[entry * FEATURES + i], v);
        }
      }
      if (POSITION_GRADIENTS) {
        float dot_grad = dot(texelFetch(table, int(entry)), grad);
        // d w / d f_d: the other two weights, signed by which side of the cell the corner is on.
        vec3 sign_d = mix(vec3(-1.0), vec3(1.0), upper);
        vec3 dw = sign_d * vec3(w3.y * w3.z, w3.x * w3.z, w3.x * w3.y);
        dx += dot_grad * level.scale * dw;
      }
    }
  }
  if (POSITION_GRADIENTS) position_gradients[s] = vec4(dx, 0.0);
}
