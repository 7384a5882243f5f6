#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
//! variant field_mlp_forward
//! variant field_mlp_forward_masks -DFIELD_SAVE_MASKS
//! variant field_mlp_density -DFIELD_DENSITY_ONLY
//! variant field_mlp_forward_colour -DFIELD_COLOUR_ONLY
// The field per sample: positions -> hash-grid features -> both decoders -> density (and rgb
// plus what the backward pass needs). The features are encoded here, in registers, instead of
// being read from a buffer another kernel wrote: the decoders' inputs never leave the invocation.
// field_mlp_forward keeps the features and every layer's activations, which the weight
// gradients need; field_mlp_forward_masks keeps only what gradients with respect to the
// positions need (the ReLU masks, the colour and o0: 3 texels a sample instead of 28), for a
// network held fixed; field_mlp_forward_colour keeps nothing, for renderings that no backward pass
// follows (views, colour queries).
#include "common.glsl"
#include "field.h"
#include "field_mlp.glsl"
#include "field_grid.glsl"

#if !defined(FIELD_SAVE_MASKS) && !defined(FIELD_DENSITY_ONLY) && !defined(FIELD_COLOUR_ONLY)
#define FIELD_SAVE_ACTIVATIONS
#endif

layout(push_constant) uniform Push { FieldMlpPush p; };
layout(std430, binding = 2) readonly buffer Count { uint count; };
// Positions are read and activations written through texel buffers, four floats a texel
// (every width is a multiple of 4): llvmpipe vectorises texel accesses, and a GPU moves 16
// bytes a transaction.
layout(binding = 3) uniform samplerBuffer positions;  // one vec4 texel per sample
layout(std430, binding = 4) writeonly buffer Density { float density[]; };
#if defined(FIELD_SAVE_MASKS)
layout(std430, binding = 5) writeonly buffer Rgb { vec4 rgb[]; };
layout(rgba32f, binding = 6) uniform writeonly imageBuffer colour_and_o0;  // (rgb, o0)
layout(rgba32ui, binding = 7) uniform writeonly uimageBuffer relu_masks;   // hidden1's, then hidden2's
#define GRID_BINDING 8
#elif defined(FIELD_DENSITY_ONLY)
#define GRID_BINDING 5
#elif defined(FIELD_COLOUR_ONLY)
layout(std430, binding = 5) writeonly buffer Rgb { vec4 rgb[]; };
#define GRID_BINDING 6
#else
layout(std430, binding = 5) writeonly buffer Rgb { vec4 rgb[]; };
layout(rgba32f, binding = 6) uniform writeonly imageBuffer hidden1;
layout(rgba32f, binding = 7) uniform writeonly imageBuffer geometry_out;
layout(rgba32f, binding = 8) uniform writeonly imageBuffer hidden2;
layout(rgba32f, binding = 9) uniform writeonly imageBuffer features;
#define GRID_BINDING 10
#endif
layout(std140, binding = GRID_BINDING) uniform Levels { FieldLevel levels[SLAIM_FIELD_MAX_LEVELS]; };
layout(binding = GRID_BINDING + 1) uniform samplerBuffer table;  // one texel of GRID_FEATURES floats per entry
layout(constant_id = SLAIM_MLP_SPEC_GRID_FEATURES) const uint GRID_FEATURES = 2;

// Inputs 4i .. 4i+3 of the geometry decoder at x: the features of the levels that texel holds
// (zeros at levels from max_active_level on).
vec4 encoded_inputs(vec3 x, uint i) {
  const uint levels_per_texel = 4 / GRID_FEATURES;
  vec4 inputs = vec4(0.0);
  for (uint q = 0; q < levels_per_texel; ++q) {
    uint l = i * levels_per_texel + q;
    vec4 value = l < p.max_active_level ? field_level_features(x, levels[l], table) : vec4(0.0);
    for (uint f = 0; f < GRID_FEATURES; ++f) inputs[q * GRID_FEATURES + f] = value[f];
  }
  return inputs;
}

// Each decoder runs as one loop over its hidden units, four at a time: a group of hidden units
// is computed from the layer's inputs and at once added into the next layer's sums, so no
// activation is indexed by a loop variable and the loop bodies stay small (fully unrolled, the
// decoders took lavapipe five to six seconds to compile).
#if defined(FIELD_SAVE_MASKS)
// The ReLU mask bits of hidden units 4 * group .. 4 * group + 3, activations h: bit j % 32 of
// word j / 32 is set where unit j is active (widths are at most 128). The word is chosen
// without indexing by the loop variable.
uvec4 active_units(vec4 h, uint group) {
  uvec4 on = uvec4(greaterThan(h, vec4(0.0)));
  uint bits = (on.x | (on.y << 1) | (on.z << 2) | (on.w << 3)) << (4 * group % 32);
  return uvec4(equal(uvec4(0, 1, 2, 3), uvec4(group / 8))) * bits;
}
#endif

void main() {
  uint n = min(count, p.max_samples);
  uint first = slaim_global_index() * SAMPLES;
  if (first >= n) return;
  uint last = n - 1;

  vec4 x[SAMPLES][INPUTS / 4];
  vec3 position[SAMPLES];
  for (uint k = 0; k < SAMPLES; ++k) {
    position[k] = texelFetch(positions, int(min(first + k, last))).xyz;
    for (uint i = 0; i < INPUTS / 4; ++i) x[k][i] = vec4(0.0);
  }
  // One kept pass a texel of inputs: unrolled, the encoding of every sample's every level was
  // most of the kernel's code, and lavapipe took over 2 s to compile it. Each pass places its
  // texel by a select per slot, since x indexed by the loop variable would move it to memory.
  [[dont_unroll]] for (uint i = 0; i < INPUTS / 4; ++i) {
    vec4 inputs[SAMPLES];
    for (uint k = 0; k < SAMPLES; ++k) inputs[k] = encoded_inputs(position[k], i);
    for (uint t = 0; t < INPUTS / 4; ++t)
      for (uint k = 0; k < SAMPLES; ++k) x[k][t] = t == i ? inputs[k] : x[k][t];
#ifdef FIELD_SAVE_ACTIVATIONS
    for (uint k = 0; k < SAMPLES; ++k)
      if (first + k < n) imageStore(features, int((first + k) * (INPUTS / 4) + i), inputs[k]);
#endif
  }
#ifdef FIELD_DENSITY_ONLY
  const uint OUTPUTS = 1;
#else
  const uint OUTPUTS = GEOMETRY_OUTPUTS;
#endif
  float o[SAMPLES][OUTPUTS];
  for (uint k = 0; k < SAMPLES; ++k)
    for (uint m = 0; m < OUTPUTS; ++m) o[k][m] = 0.0;
#if defined(FIELD_SAVE_MASKS)
  uvec4 mask1[SAMPLES], mask2[SAMPLES];
  for (uint k = 0; k < SAMPLES; ++k) mask1[k] = mask2[k] = uvec4(0);
#endif
  [[dont_unroll]] for (uint j4 = 0; j4 < GEOMETRY_HIDDEN / 4; ++j4) {
    vec4 h[SAMPLES];
    for (uint c = 0; c < 4; ++c) {
      uint w = (4 * j4 + c) * INPUTS;
      for (uint k = 0; k < SAMPLES; ++k) {
        float acc = 0.0;
        for (uint i = 0; i < INPUTS / 4; ++i) acc += dot(geometry_weights[(w >> 2) + i], x[k][i]);
        h[k][c] = max(acc, 0.0);
      }
    }
    for (uint c = 0; c < 4; ++c)
      for (uint m = 0; m < OUTPUTS; ++m) {
        float w = w2(m, 4 * j4 + c);
        for (uint k = 0; k < SAMPLES; ++k) o[k][m] += w * h[k][c];
      }
#if defined(FIELD_SAVE_MASKS)
    for (uint k = 0; k < SAMPLES; ++k) mask1[k] |= active_units(h[k], j4);
#elif defined(FIELD_SAVE_ACTIVATIONS)
    for (uint k = 0; k < SAMPLES; ++k)
      if (first + k < n) imageStore(hidden1, int((first + k) * (GEOMETRY_HIDDEN / 4) + j4), h[k]);
#endif
  }
#ifdef FIELD_DENSITY_ONLY
  for (uint k = 0; k < SAMPLES; ++k)
    if (first + k < n) density[first + k] = exp(min(o[k][0], FIELD_DENSITY_MAX_LOG));
#else
  vec3 z[SAMPLES];
  for (uint k = 0; k < SAMPLES; ++k) z[k] = vec3(0.0);
  [[dont_unroll]] for (uint j4 = 0; j4 < COLOUR_HIDDEN / 4; ++j4) {
    vec4 h[SAMPLES];
    for (uint c = 0; c < 4; ++c) {
      uint j = 4 * j4 + c;
      for (uint k = 0; k < SAMPLES; ++k) {
        float acc = 0.0;
        for (uint i = 0; i < COLOUR_INPUTS; ++i) acc += w3(j, i) * o[k][i + 1];
        h[k][c] = max(acc, 0.0);
      }
    }
    for (uint c = 0; c < 4; ++c) {
      uint j = 4 * j4 + c;
      vec3 w = vec3(w4(0, j), w4(1, j), w4(2, j));
      for (uint k = 0; k < SAMPLES; ++k) z[k] += w * h[k][c];
    }
#if defined(FIELD_SAVE_MASKS)
    for (uint k = 0; k < SAMPLES; ++k) mask2[k] |= active_units(h[k], j4);
#elif defined(FIELD_SAVE_ACTIVATIONS)
    for (uint k = 0; k < SAMPLES; ++k)
      if (first + k < n) imageStore(hidden2, int((first + k) * (COLOUR_HIDDEN / 4) + j4), h[k]);
#endif
  }
  for (uint k = 0; k < SAMPLES; ++k) {
    uint s = first + k;
    if (s >= n) break;
    density[s] = exp(min(o[k][0], FIELD_DENSITY_MAX_LOG));
    vec3 colour = 1.0 / (1.0 + exp(-z[k]));
    rgb[s] = vec4(colour, 0.0);
#ifdef FIELD_SAVE_MASKS
    imageStore(colour_and_o0, int(s), vec4(colour, o[k][0]));
    imageStore(relu_masks, int(2 * s), mask1[k]);
    imageStore(relu_masks, int(2 * s + 1), mask2[k]);
#elif defined(FIELD_SAVE_ACTIVATIONS)
    for (uint m = 0; m < GEOMETRY_OUTPUTS / 4; ++m)
      imageStore(geometry_out, int(s * (GEOMETRY_OUTPUTS / 4) + m),
                 vec4(o[k][4 * m], o[k][4 * m + 1], o[k][4 * m + 2], o[k][4 * m + 3]));
#endif
  }
#endif
}
