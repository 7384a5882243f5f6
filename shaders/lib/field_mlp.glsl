#ifndef SLAIM_FIELD_MLP_GLSL
#define SLAIM_FIELD_MLP_GLSL
#include "field.h"
// Shapes of the two decoders (no biases), weights row-major [out][in]:
//   geometry: W1 [GEOMETRY_HIDDEN][INPUTS], W2 [GEOMETRY_OUTPUTS][GEOMETRY_HIDDEN]
//   colour:   W3 [COLOR_HIDDEN][GEOMETRY_OUTPUTS - 1], W4 [3][COLOR_HIDDEN]
// Each invocation handles SAMPLES consecutive samples so that every weight read from the
// uniform buffer feeds SAMPLES multiply-adds.
layout(constant_id = SLAIM_MLP_SPEC_INPUTS) const uint INPUTS = 32;
layout(constant_id = SLAIM_MLP_SPEC_GEOMETRY_HIDDEN) const uint GEOMETRY_HIDDEN = 32;
layout(constant_id = SLAIM_MLP_SPEC_GEOMETRY_OUTPUTS) const uint GEOMETRY_OUTPUTS = 16;
layout(constant_id = SLAIM_MLP_SPEC_COLOUR_HIDDEN) const uint COLOUR_HIDDEN = 32;
layout(constant_id = SLAIM_MLP_SPEC_SAMPLES) const uint SAMPLES = 1;
layout(constant_id = SLAIM_MLP_SPEC_GEOMETRY_VEC4) const uint GEOMETRY_VEC4 = 384;
layout(constant_id = SLAIM_MLP_SPEC_COLOUR_VEC4) const uint COLOUR_VEC4 = 144;

const uint COLOUR_INPUTS = GEOMETRY_OUTPUTS - 1;
const uint W2_OFFSET = GEOMETRY_HIDDEN * INPUTS;
const uint W4_OFFSET = COLOUR_HIDDEN * COLOUR_INPUTS;

layout(std140, binding = 0) uniform GeometryWeights { vec4 geometry_weights[GEOMETRY_VEC4]; };
layout(std140, binding = 1) uniform ColourWeights { vec4 colour_weights[COLOUR_VEC4]; };

float w1(uint out_index, uint in_index) {
  uint i = out_index * INPUTS + in_index;
  return geometry_weights[i >> 2][i & 3u];
}
float w2(uint out_index, uint in_index) {
  uint i = W2_OFFSET + out_index * GEOMETRY_HIDDEN + in_index;
  return geometry_weights[i >> 2][i & 3u];
}
float w3(uint out_index, uint in_index) {
  uint i = out_index * COLOUR_INPUTS + in_index;
  return colour_weights[i >> 2][i & 3u];
}
float w4(uint out_index, uint in_index) {
  uint i = W4_OFFSET + out_index * COLOUR_HIDDEN + in_index;
  return colour_weights[i >> 2][i & 3u];
}

// sigma = exp(o0); the argument is capped where float exp would overflow so that sigma*dt
// stays finite.
const float FIELD_DENSITY_MAX_LOG = 88.0;
// Backward uses d sigma / d o0 = exp(min(o0, 15)), instant-ngp's truncated exponential.
const float FIELD_DENSITY_GRAD_MAX_LOG = 15.0;

#endif
