#version 450
#extension GL_GOOGLE_include_directive : require
//! variant field_mlp_backward_inputs
// The geometry decoder's input gradients, dL/d(features) = W1^T dL/d(hidden1), from the
// hidden-layer gradients field_mlp_backward stored for the weight gradients, SAMPLES consecutive
// items per invocation. A kernel of its own so that neither pipeline takes lavapipe 2 s to
// compile (field_mlp_backward with this part took 2.0-2.1 s). Items are dense, as that kernel
// writes them.
#include "common.glsl"
#include "field.h"
#include "field_mlp.glsl"

layout(push_constant) uniform Push { FieldMlpPush p; };
layout(std430, binding = 2) readonly buffer Count { uint count; };
layout(binding = 3) uniform samplerBuffer grad_hidden1;  // RGBA32F
layout(rgba32f, binding = 4) uniform writeonly imageBuffer grad_features;

void main() {
  uint n = min(count, p.max_samples);
  uint first = slaim_global_index() * SAMPLES;
  if (first >= n) return;
  uint samples = min(SAMPLES, n - first);

  float dh1[SAMPLES][GEOMETRY_HIDDEN];
  for (uint k = 0; k < SAMPLES; ++k) {
    int item = int(min(first + k, n - 1));
    for (uint j4 = 0; j4 < GEOMETRY_HIDDEN / 4; ++j4) {
      vec4 v = texelFetch(grad_hidden1, item * int(GEOMETRY_HIDDEN / 4) + int(j4));
      for (uint c = 0; c < 4; ++c) dh1[k][4 * j4 + c] = v[c];
    }
  }
  for (uint i4 = 0; i4 < INPUTS / 4; ++i4) {
    vec4 acc[SAMPLES];
    for (uint k = 0; k < SAMPLES; ++k) acc[k] = vec4(0.0);
    for (uint j = 0; j < GEOMETRY_HIDDEN; ++j) {
      vec4 w = vec4(w1(j, 4 * i4), w1(j, 4 * i4 + 1), w1(j, 4 * i4 + 2), w1(j, 4 * i4 + 3));
      for (uint k = 0; k < SAMPLES; ++k) acc[k] += w * dh1[k][j];
    }
    for (uint k = 0; k < SAMPLES; ++k)
      if (k < samples) imageStore(grad_features, int((first + k) * (INPUTS / 4) + i4), acc[k]);
  }
}
