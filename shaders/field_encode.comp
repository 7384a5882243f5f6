#version 450
#extension GL_GOOGLE_include_directive : require
// Multiresolution hash-grid encoding: positions vec4[n] -> features float[n][LEVELS*FEATURES].
#include "common.glsl"
#include "field.h"
#include "field_grid.glsl"

layout(constant_id = SLAIM_FIELD_SPEC_LEVELS) const uint LEVELS = 16;
layout(constant_id = SLAIM_FIELD_SPEC_FEATURES) const uint FEATURES = 2;

layout(push_constant) uniform Push { FieldEncodePush p; };
layout(std140, binding = 0) uniform Levels { FieldLevel levels[SLAIM_FIELD_MAX_LEVELS]; };
layout(binding = 1) uniform samplerBuffer table;  // one texel of FEATURES floats per entry
layout(std430, binding = 2) readonly buffer Count { uint count; };
// Texel buffers rather than storage buffers: llvmpipe vectorises their accesses.
layout(binding = 3) uniform samplerBuffer positions;                // one vec4 texel per sample
layout(rgba32f, binding = 4) uniform writeonly imageBuffer features;  // 4 features a texel

// Features stay in registers until they are stored four at a time: one vec4 store instead of
// four scalar ones (LEVELS * FEATURES is a multiple of 4, checked on the host).
const uint WIDTH = LEVELS * FEATURES;

void main() {
  uint s = slaim_global_index();
  if (s >= min(count, p.max_samples)) return;
  vec3 x = texelFetch(positions, int(s)).xyz;
  float out_features[WIDTH];
  for (uint l = 0; l < LEVELS; ++l) {
    vec4 value = l < p.max_active_level ? field_level_features(x, levels[l], table) : vec4(0.0);
    for (uint i = 0; i < FEATURES; ++i) out_features[l * FEATURES + i] = value[i];
  }
  uint out_base = s * (p.feature_stride / 4);
  for (uint i = 0; i < WIDTH / 4; ++i)
    imageStore(features, int(out_base + i),
               vec4(out_features[4 * i], out_features[4 * i + 1], out_features[4 * i + 2], out_features[4 * i + 3]));
}
