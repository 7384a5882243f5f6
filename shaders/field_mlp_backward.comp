#version 450
#extension GL_GOOGLE_include_directive : require
// Both decoders backward per sample, from the stored activations: writes the gradients at
// every layer's output (for the weight-gradient reduction) and dL/d(features).
#include "common.glsl"
#include "field.h"
#include "field_mlp.glsl"

layout(push_constant) uniform Push { FieldMlpPush p; };
layout(std430, binding = 2) readonly buffer Count { uint count; };
layout(std430, binding = 3) readonly buffer GradDensity { float grad_density[]; };
layout(std430, binding = 4) readonly buffer GradRgb { vec4 grad_rgb[]; };
layout(std430, binding = 5) readonly buffer Hidden1 { float hidden1[]; };
layout(std430, binding = 6) readonly buffer GeometryOut { float geometry_out[]; };
layout(std430, binding = 7) readonly buffer Hidden2 { float hidden2[]; };
layout(std430, binding = 8) writeonly buffer GradHidden1 { float grad_hidden1[]; };
layout(std430, binding = 9) writeonly buffer GradGeometryOut { float grad_geometry_out[]; };
layout(std430, binding = 10) writeonly buffer GradHidden2 { float grad_hidden2[]; };
layout(std430, binding = 11) writeonly buffer GradColor { vec4 grad_color[]; };
layout(std430, binding = 12) writeonly buffer GradFeatures { float grad_features[]; };

void main() {
  uint n = min(count, p.max_samples);
  uint s = slaim_global_index();
  if (s >= n) return;

  float h2[COLOR_HIDDEN];
  for (uint j = 0; j < COLOR_HIDDEN; ++j) h2[j] = hidden2[s * COLOR_HIDDEN + j];
  vec3 z = vec3(0.0);
  for (uint j = 0; j < COLOR_HIDDEN; ++j) z += vec3(w4(0, j), w4(1, j), w4(2, j)) * h2[j];
  vec3 c = 1.0 / (1.0 + exp(-z));
  vec3 dz = grad_rgb[s].xyz * c * (vec3(1.0) - c);
  grad_color[s] = vec4(dz, 0.0);

  float dh2[COLOR_HIDDEN];
  for (uint j = 0; j < COLOR_HIDDEN; ++j) {
    float d = dot(vec3(w4(0, j), w4(1, j), w4(2, j)), dz);
    dh2[j] = h2[j] > 0.0 ? d : 0.0;
    grad_hidden2[s * COLOR_HIDDEN + j] = dh2[j];
  }
  float o0 = geometry_out[s * GEOMETRY_OUTPUTS];
  float dout[GEOMETRY_OUTPUTS];
  dout[0] = grad_density[s] * exp(min(o0, FIELD_DENSITY_GRAD_MAX_LOG));
  for (uint i = 0; i < COLOR_INPUTS; ++i) {
    float d = 0.0;
    for (uint j = 0; j < COLOR_HIDDEN; ++j) d += w3(j, i) * dh2[j];
    dout[i + 1] = d;
  }
  for (uint m = 0; m < GEOMETRY_OUTPUTS; ++m) grad_geometry_out[s * GEOMETRY_OUTPUTS + m] = dout[m];

  float dh1[GEOMETRY_HIDDEN];
  for (uint j = 0; j < GEOMETRY_HIDDEN; ++j) {
    float d = 0.0;
    for (uint m = 0; m < GEOMETRY_OUTPUTS; ++m) d += w2(m, j) * dout[m];
    dh1[j] = hidden1[s * GEOMETRY_HIDDEN + j] > 0.0 ? d : 0.0;
    grad_hidden1[s * GEOMETRY_HIDDEN + j] = dh1[j];
  }
  for (uint i = 0; i < INPUTS; ++i) {
    float d = 0.0;
    for (uint j = 0; j < GEOMETRY_HIDDEN; ++j) d += w1(j, i) * dh1[j];
    grad_features[s * INPUTS + i] = d;
  }
}
