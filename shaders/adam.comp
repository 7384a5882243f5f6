#version 450
#extension GL_GOOGLE_include_directive : require
//! variant adam
//! variant adam_vec4 -DADAM_VEC4
// One Adam step with L2 regularisation folded into the gradient (instant-ngp's settings).
// adam_vec4 steps four parameters an invocation, for groups without blocks whose size is a
// multiple of 4 (the hash table and the decoders): one 16-byte access per buffer instead of
// four, which llvmpipe runs as one scalar access per lane either way.
#include "common.glsl"
#include "field.h"

layout(push_constant) uniform Push { AdamPush p; };
#ifdef ADAM_VEC4
#define ADAM_VALUE vec4
#else
#define ADAM_VALUE float
#endif
layout(std430, binding = 0) buffer Parameters { ADAM_VALUE parameters[]; };
layout(std430, binding = 1) readonly buffer Gradients { ADAM_VALUE gradients[]; };
layout(std430, binding = 2) buffer FirstMoments { ADAM_VALUE first_moments[]; };
layout(std430, binding = 3) buffer SecondMoments { ADAM_VALUE second_moments[]; };
layout(std430, binding = 4) readonly buffer ActiveBlocks { uint active_blocks[]; };

ADAM_VALUE stepped(ADAM_VALUE w, ADAM_VALUE g, ADAM_VALUE m, ADAM_VALUE v, float learning_rate) {
  ADAM_VALUE m_hat = m / p.bias_correction1;
  ADAM_VALUE v_hat = v / p.bias_correction2;
  return w - learning_rate * m_hat / (sqrt(v_hat) + p.epsilon);
}

void main() {
  uint i = slaim_global_index();
#ifdef ADAM_VEC4
  // p.count is in vec4s here.
  if (i >= p.count) return;
  vec4 g = gradients[i];
  // Sparse update, as instant-ngp does for its hash tables: untouched entries keep their moments.
  bvec4 touched = p.skip_zero_gradients != 0u ? notEqual(g, vec4(0.0)) : bvec4(true);
  if (!any(touched)) return;
  vec4 w = parameters[i];
  vec4 m_before = first_moments[i], v_before = second_moments[i];
  g += p.l2 * w;
  vec4 m = mix(g, m_before, p.beta1);
  vec4 v = mix(g * g, v_before, p.beta2);
  first_moments[i] = mix(m_before, m, touched);
  second_moments[i] = mix(v_before, v, touched);
  parameters[i] = mix(w, stepped(w, g, m, v, p.learning_rate), touched);
#else
  if (i >= p.count) return;
  float learning_rate = p.learning_rate;
  if (p.block != 0u) {
    // Inactive blocks (a pose slot that stays fixed) keep parameters and moments.
    if (active_blocks[i / p.block] == 0u) return;
    if (i % p.block >= p.split) learning_rate = p.tail_learning_rate;
  }
  float g = gradients[i];
  // Sparse update, as instant-ngp does for its hash tables: untouched entries keep their moments.
  if (p.skip_zero_gradients != 0u && g == 0.0) return;
  float w = parameters[i];
  g += p.l2 * w;
  float m = mix(g, first_moments[i], p.beta1);
  float v = mix(g * g, second_moments[i], p.beta2);
  first_moments[i] = m;
  second_moments[i] = v;
  parameters[i] = stepped(w, g, m, v, learning_rate);
#endif
}
