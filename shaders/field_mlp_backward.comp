#version 450
#extension GL_GOOGLE_include_directive : require
//! variant field_mlp_backward
//! variant field_mlp_backward_masks -DFIELD_FROM_MASKS -DFIELD_THROUGH_ENCODING
//! variant field_mlp_backward_masks_features -DFIELD_FROM_MASKS
// Both decoders backward, SAMPLES consecutive samples per invocation so that every weight read
// feeds SAMPLES multiply-adds; every loop over the samples runs to the constant SAMPLES so that
// the per-sample arrays stay in registers. Each layer's gradients are
// stored as soon as they are complete: held to the end, every layer's were live at once, which
// took lavapipe's compiler a third longer.
// field_mlp_backward reads every layer's activations (field_mlp_forward) and writes the
// gradients at every layer's output for the weight-gradient reduction, and
// field_mlp_backward_inputs goes on from its hidden-layer gradients to dL/d(features) (in one
// kernel, lavapipe took 2.0-2.1 s to compile the two); field_mlp_backward_masks
// reads only the ReLU masks, the colour and o0 (field_mlp_forward_masks), for a network held
// fixed, and goes on through the hash-grid encoding to dL/d(position): the feature gradients
// never leave the invocation. field_mlp_backward_masks_features reads the same and writes
// dL/d(features), for a hash grid trained under decoders held fixed: no layer's activations or
// gradients pass through memory, and no weight gradients follow. Activations are read and
// results written through texel buffers four values a texel.
// INDEXED: item c differentiates sample sample_index[c], whose activations and upstream
// gradients sit at that index; the results are written at c, densely, for the kernels after.
#include "common.glsl"
#include "field.h"
#include "field_mlp.glsl"
#include "field_grid.glsl"

layout(push_constant) uniform Push { FieldMlpPush p; };
layout(std430, binding = 2) readonly buffer Count { uint count; };
layout(binding = 3) uniform samplerBuffer grad_density;  // R32F
layout(binding = 4) uniform samplerBuffer grad_rgb;      // RGBA32F
#ifdef FIELD_FROM_MASKS
layout(binding = 5) uniform samplerBuffer colour_and_o0;  // RGBA32F: (rgb, o0)
layout(binding = 6) uniform usamplerBuffer relu_masks;    // RGBA32UI: hidden1's, then hidden2's
bool unit_active(uvec4 mask, uint unit) { return (mask[unit / 32] & (1u << (unit % 32))) != 0u; }
#ifdef FIELD_THROUGH_ENCODING
layout(std430, binding = 7) writeonly buffer PositionGradients { vec4 position_gradients[]; };
layout(binding = 8) uniform usamplerBuffer sample_index;  // R32UI
layout(std140, binding = 9) uniform Levels { FieldLevel levels[SLAIM_FIELD_MAX_LEVELS]; };
layout(binding = 10) uniform samplerBuffer table;      // one texel of GRID_FEATURES floats per entry
layout(binding = 11) uniform samplerBuffer positions;  // one vec4 texel per sample
layout(constant_id = SLAIM_MLP_SPEC_GRID_FEATURES) const uint GRID_FEATURES = 2;
#else
layout(rgba32f, binding = 7) uniform writeonly imageBuffer grad_features;
layout(binding = 8) uniform usamplerBuffer sample_index;  // R32UI
#endif
#else
layout(binding = 5) uniform samplerBuffer hidden1;       // RGBA32F
layout(binding = 6) uniform samplerBuffer geometry_out;  // RGBA32F
layout(binding = 7) uniform samplerBuffer hidden2;       // RGBA32F
layout(rgba32f, binding = 8) uniform writeonly imageBuffer grad_hidden1;
layout(rgba32f, binding = 9) uniform writeonly imageBuffer grad_geometry_out;
layout(rgba32f, binding = 10) uniform writeonly imageBuffer grad_hidden2;
layout(rgba32f, binding = 11) uniform writeonly imageBuffer grad_colour;
layout(binding = 12) uniform usamplerBuffer sample_index;  // R32UI
#endif
layout(constant_id = SLAIM_MLP_SPEC_INDEXED) const bool INDEXED = false;

int saved_sample(uint item) { return INDEXED ? int(texelFetch(sample_index, int(item)).x) : int(item); }

void main() {
  uint n = min(count, p.max_samples);
  uint first = slaim_global_index() * SAMPLES;
  if (first >= n) return;
  uint samples = min(SAMPLES, n - first);

  int sample_at[SAMPLES];
  for (uint k = 0; k < SAMPLES; ++k) sample_at[k] = saved_sample(min(first + k, n - 1));
  float dh2[SAMPLES][COLOUR_HIDDEN];
  float dout[SAMPLES][GEOMETRY_OUTPUTS];
  for (uint k = 0; k < SAMPLES; ++k) {
    int s = sample_at[k];
#ifdef FIELD_FROM_MASKS
    vec4 saved = texelFetch(colour_and_o0, s);
    vec3 c = saved.xyz;
    float o0 = saved.w;
    uvec4 mask2 = texelFetch(relu_masks, 2 * s + 1);
    vec3 dz = texelFetch(grad_rgb, s).xyz * c * (vec3(1.0) - c);
    for (uint j = 0; j < COLOUR_HIDDEN; ++j) {
      float d = dot(vec3(w4(0, j), w4(1, j), w4(2, j)), dz);
      dh2[k][j] = unit_active(mask2, j) ? d : 0.0;
    }
#else
    float h2[COLOUR_HIDDEN];
    for (uint j = 0; j < COLOUR_HIDDEN / 4; ++j) {
      vec4 v = texelFetch(hidden2, s * int(COLOUR_HIDDEN / 4) + int(j));
      for (uint c = 0; c < 4; ++c) h2[4 * j + c] = v[c];
    }
    vec3 z = vec3(0.0);
    for (uint j = 0; j < COLOUR_HIDDEN; ++j) z += vec3(w4(0, j), w4(1, j), w4(2, j)) * h2[j];
    vec3 c = 1.0 / (1.0 + exp(-z));
    vec3 dz = texelFetch(grad_rgb, s).xyz * c * (vec3(1.0) - c);
    if (k < samples) imageStore(grad_colour, int(first + k), vec4(dz, 0.0));
    for (uint j = 0; j < COLOUR_HIDDEN; ++j) {
      float d = dot(vec3(w4(0, j), w4(1, j), w4(2, j)), dz);
      dh2[k][j] = h2[j] > 0.0 ? d : 0.0;
    }
    if (k < samples)
      for (uint j = 0; j < COLOUR_HIDDEN / 4; ++j)
        imageStore(grad_hidden2, int(first + k) * int(COLOUR_HIDDEN / 4) + int(j),
                   vec4(dh2[k][4 * j], dh2[k][4 * j + 1], dh2[k][4 * j + 2], dh2[k][4 * j + 3]));
    float o0 = texelFetch(geometry_out, s * int(GEOMETRY_OUTPUTS / 4)).x;
#endif
    dout[k][0] = texelFetch(grad_density, s).x * exp(min(o0, FIELD_DENSITY_GRAD_MAX_LOG));
  }
  for (uint i = 0; i < COLOUR_INPUTS; ++i) {
    float acc[SAMPLES];
    for (uint k = 0; k < SAMPLES; ++k) acc[k] = 0.0;
    for (uint j = 0; j < COLOUR_HIDDEN; ++j) {
      float w = w3(j, i);
      for (uint k = 0; k < SAMPLES; ++k) acc[k] += w * dh2[k][j];
    }
    for (uint k = 0; k < SAMPLES; ++k) dout[k][i + 1] = acc[k];
  }
#ifndef FIELD_FROM_MASKS
  for (uint k = 0; k < SAMPLES; ++k)
    if (k < samples)
      for (uint m = 0; m < GEOMETRY_OUTPUTS / 4; ++m)
        imageStore(grad_geometry_out, int(first + k) * int(GEOMETRY_OUTPUTS / 4) + int(m),
                   vec4(dout[k][4 * m], dout[k][4 * m + 1], dout[k][4 * m + 2], dout[k][4 * m + 3]));
#endif
  float dh1[SAMPLES][GEOMETRY_HIDDEN];
  for (uint j4 = 0; j4 < GEOMETRY_HIDDEN / 4; ++j4) {
    bvec4 live[SAMPLES];
    for (uint k = 0; k < SAMPLES; ++k) {
      int s = sample_at[k];
#ifdef FIELD_FROM_MASKS
      uvec4 mask1 = texelFetch(relu_masks, 2 * s);
      live[k] = bvec4(unit_active(mask1, 4 * j4), unit_active(mask1, 4 * j4 + 1), unit_active(mask1, 4 * j4 + 2), unit_active(mask1, 4 * j4 + 3));
#else
      live[k] = greaterThan(texelFetch(hidden1, s * int(GEOMETRY_HIDDEN / 4) + int(j4)), vec4(0.0));
#endif
    }
    for (uint c = 0; c < 4; ++c) {
      uint j = 4 * j4 + c;
      float acc[SAMPLES];
      for (uint k = 0; k < SAMPLES; ++k) acc[k] = 0.0;
      for (uint m = 0; m < GEOMETRY_OUTPUTS; ++m) {
        float w = w2(m, j);
        for (uint k = 0; k < SAMPLES; ++k) acc[k] += w * dout[k][m];
      }
      for (uint k = 0; k < SAMPLES; ++k) dh1[k][j] = live[k][c] ? acc[k] : 0.0;
    }
#ifndef FIELD_FROM_MASKS
    for (uint k = 0; k < SAMPLES; ++k)
      if (k < samples)
        imageStore(grad_hidden1, int(first + k) * int(GEOMETRY_HIDDEN / 4) + int(j4),
                   vec4(dh1[k][4 * j4], dh1[k][4 * j4 + 1], dh1[k][4 * j4 + 2], dh1[k][4 * j4 + 3]));
#endif
  }
#ifdef FIELD_THROUGH_ENCODING
  vec3 x[SAMPLES], dx[SAMPLES];
  for (uint k = 0; k < SAMPLES; ++k) {
    x[k] = texelFetch(positions, sample_at[k]).xyz;
    dx[k] = vec3(0.0);
  }
  const uint levels_per_texel = 4 / GRID_FEATURES;
  const uint active_levels = min(INPUTS / GRID_FEATURES, p.max_active_level);
#endif
#ifdef FIELD_FROM_MASKS
  for (uint i4 = 0; i4 < INPUTS / 4; ++i4) {
    vec4 acc[SAMPLES];
    for (uint k = 0; k < SAMPLES; ++k) acc[k] = vec4(0.0);
    for (uint j = 0; j < GEOMETRY_HIDDEN; ++j) {
      vec4 w = vec4(w1(j, 4 * i4), w1(j, 4 * i4 + 1), w1(j, 4 * i4 + 2), w1(j, 4 * i4 + 3));
      for (uint k = 0; k < SAMPLES; ++k) acc[k] += w * dh1[k][j];
    }
#ifdef FIELD_THROUGH_ENCODING
    for (uint q = 0; q < levels_per_texel; ++q) {
      uint l = i4 * levels_per_texel + q;
      if (l >= active_levels) continue;
      FieldLevel level = levels[l];
      for (uint k = 0; k < SAMPLES; ++k) {
        vec4 grad = vec4(0.0);
        for (uint f = 0; f < GRID_FEATURES; ++f) grad[f] = acc[k][q * GRID_FEATURES + f];
        if (grad == vec4(0.0)) continue;
        uvec3 base;
        vec3 f;
        field_cell(x[k], level, base, f);
        uint entries[8];
        for (uint c = 0; c < 8; ++c) entries[c] = field_entry(level, base + corner_offset(c));
        field_add_position_gradient(f, entries, level, table, grad, dx[k]);
      }
    }
#else
    for (uint k = 0; k < SAMPLES; ++k)
      if (k < samples) imageStore(grad_features, int((first + k) * (INPUTS / 4) + i4), acc[k]);
#endif
  }
#endif
#ifdef FIELD_THROUGH_ENCODING
  for (uint k = 0; k < SAMPLES; ++k)
    if (k < samples) position_gradients[sample_at[k]] = vec4(dx[k], 0.0);
#endif
}
