#version 450
#extension GL_GOOGLE_include_directive : require
// gradient[i] += sum over workgroups (in order) of partials[group][partial_offset + i].
#include "common.glsl"
#include "field.h"

layout(push_constant) uniform Push { FieldWeightReducePush p; };
layout(std430, binding = 0) readonly buffer Count { uint count; };
layout(std430, binding = 1) readonly buffer Partials { float partials[]; };
layout(std430, binding = 2) buffer Gradients { float gradients[]; };

void main() {
  uint i = slaim_global_index();
  if (i >= p.weights) return;
  uint n = min(count, p.max_samples);
  uint groups = (n + SLAIM_FIELD_WEIGHT_GRAD_CHUNK - 1) / SLAIM_FIELD_WEIGHT_GRAD_CHUNK;
  float sum = 0.0;
  for (uint g = 0; g < groups; ++g) sum += partials[g * p.group_stride + p.partial_offset + i];
  gradients[i] += sum;
}
