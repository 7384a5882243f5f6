#version 450
#extension GL_GOOGLE_include_directive : require
//! variant field_mlp_forward
//! variant field_mlp_forward_masks -DFIELD_SAVE_MASKS
//! variant field_mlp_density -DFIELD_DENSITY_ONLY
// Both decoders per sample: features -> density (and rgb plus what the backward pass needs).
// field_mlp_forward keeps every layer's activations, which the weight gradients need;
// field_mlp_forward_masks keeps only what gradients with respect to the features need (the
// ReLU masks, the colour and o0: 3 texels a sample instead of 20), for a network held fixed.
#include "common.glsl"
#include "field.h"
#include "field_mlp.glsl"

layout(push_constant) uniform Push { FieldMlpPush p; };
layout(std430, binding = 2) readonly buffer Count { uint count; };
// Features are read and activations written through texel buffers, four floats a texel
// (every width is a multiple of 4): llvmpipe vectorises texel accesses, and a GPU moves 16
// bytes a transaction.
layout(binding = 3) uniform samplerBuffer features;  // RGBA32F
layout(std430, binding = 4) writeonly buffer Density { float density[]; };
#if defined(FIELD_SAVE_MASKS)
layout(std430, binding = 5) writeonly buffer Rgb { vec4 rgb[]; };
layout(rgba32f, binding = 6) uniform writeonly imageBuffer colour_and_o0;  // (rgb, o0)
layout(rgba32ui, binding = 7) uniform writeonly uimageBuffer relu_masks;   // hidden1's, then hidden2's
#elif !defined(FIELD_DENSITY_ONLY)
layout(std430, binding = 5) writeonly buffer Rgb { vec4 rgb[]; };
layout(rgba32f, binding = 6) uniform writeonly imageBuffer hidden1;
layout(rgba32f, binding = 7) uniform writeonly imageBuffer geometry_out;
layout(rgba32f, binding = 8) uniform writeonly imageBuffer hidden2;
#endif

void main() {
  uint n = min(count, p.max_samples);
  uint first = slaim_global_index() * SAMPLES;
  if (first >= n) return;
  uint last = n - 1;

  float x[SAMPLES][INPUTS];
  for (uint k = 0; k < SAMPLES; ++k) {
    uint s = min(first + k, last);
    for (uint i = 0; i < INPUTS / 4; ++i) {
      vec4 v = texelFetch(features, int(s * (INPUTS / 4) + i));
      for (uint c = 0; c < 4; ++c) x[k][4 * i + c] = v[c];
    }
  }
  float h1[SAMPLES][GEOMETRY_HIDDEN];
  for (uint j = 0; j < GEOMETRY_HIDDEN; ++j) {
    float acc[SAMPLES];
    for (uint k = 0; k < SAMPLES; ++k) acc[k] = 0.0;
    for (uint i = 0; i < INPUTS; ++i) {
      float w = w1(j, i);
      for (uint k = 0; k < SAMPLES; ++k) acc[k] += w * x[k][i];
    }
    for (uint k = 0; k < SAMPLES; ++k) h1[k][j] = max(acc[k], 0.0);
  }
#ifdef FIELD_DENSITY_ONLY
  for (uint k = 0; k < SAMPLES; ++k) {
    float o0 = 0.0;
    for (uint j = 0; j < GEOMETRY_HIDDEN; ++j) o0 += w2(0, j) * h1[k][j];
    if (first + k < n) density[first + k] = exp(min(o0, FIELD_DENSITY_MAX_LOG));
  }
#else
  float o[SAMPLES][GEOMETRY_OUTPUTS];
  for (uint m = 0; m < GEOMETRY_OUTPUTS; ++m) {
    float acc[SAMPLES];
    for (uint k = 0; k < SAMPLES; ++k) acc[k] = 0.0;
    for (uint j = 0; j < GEOMETRY_HIDDEN; ++j) {
      float w = w2(m, j);
      for (uint k = 0; k < SAMPLES; ++k) acc[k] += w * h1[k][j];
    }
    for (uint k = 0; k < SAMPLES; ++k) o[k][m] = acc[k];
  }
  float h2[SAMPLES][COLOUR_HIDDEN];
  for (uint j = 0; j < COLOUR_HIDDEN; ++j) {
    float acc[SAMPLES];
    for (uint k = 0; k < SAMPLES; ++k) acc[k] = 0.0;
    for (uint i = 0; i < COLOUR_INPUTS; ++i) {
      float w = w3(j, i);
      for (uint k = 0; k < SAMPLES; ++k) acc[k] += w * o[k][i + 1];
    }
    for (uint k = 0; k < SAMPLES; ++k) h2[k][j] = max(acc[k], 0.0);
  }
  for (uint k = 0; k < SAMPLES; ++k) {
    uint s = first + k;
    if (s >= n) break;
    vec3 z = vec3(0.0);
    for (uint j = 0; j < COLOUR_HIDDEN; ++j) z += vec3(w4(0, j), w4(1, j), w4(2, j)) * h2[k][j];
    density[s] = exp(min(o[k][0], FIELD_DENSITY_MAX_LOG));
    vec3 colour = 1.0 / (1.0 + exp(-z));
    rgb[s] = vec4(colour, 0.0);
#ifdef FIELD_SAVE_MASKS
    // Bit j % 32 of word j / 32 is set where unit j is active (widths are at most 128).
    uvec4 mask1 = uvec4(0), mask2 = uvec4(0);
    for (uint j = 0; j < GEOMETRY_HIDDEN; ++j)
      if (h1[k][j] > 0.0) mask1[j / 32] |= 1u << (j % 32);
    for (uint j = 0; j < COLOUR_HIDDEN; ++j)
      if (h2[k][j] > 0.0) mask2[j / 32] |= 1u << (j % 32);
    imageStore(colour_and_o0, int(s), vec4(colour, o[k][0]));
    imageStore(relu_masks, int(2 * s), mask1);
    imageStore(relu_masks, int(2 * s + 1), mask2);
#else
    for (uint j = 0; j < GEOMETRY_HIDDEN / 4; ++j)
      imageStore(hidden1, int(s * (GEOMETRY_HIDDEN / 4) + j),
                 vec4(h1[k][4 * j], h1[k][4 * j + 1], h1[k][4 * j + 2], h1[k][4 * j + 3]));
    for (uint m = 0; m < GEOMETRY_OUTPUTS / 4; ++m)
      imageStore(geometry_out, int(s * (GEOMETRY_OUTPUTS / 4) + m),
                 vec4(o[k][4 * m], o[k][4 * m + 1], o[k][4 * m + 2], o[k][4 * m + 3]));
    for (uint j = 0; j < COLOUR_HIDDEN / 4; ++j)
      imageStore(hidden2, int(s * (COLOUR_HIDDEN / 4) + j),
                 vec4(h2[k][4 * j], h2[k][4 * j + 1], h2[k][4 * j + 2], h2[k][4 * j + 3]));
#endif
  }
#endif
}
