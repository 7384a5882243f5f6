#version 450
#extension GL_GOOGLE_include_directive : require
// One Adam step with L2 regularisation folded into the gradient (instant-ngp's settings).
#include "common.glsl"
#include "field.h"

layout(push_constant) uniform Push { AdamPush p; };
layout(std430, binding = 0) buffer Parameters { float parameters[]; };
layout(std430, binding = 1) readonly buffer Gradients { float gradients[]; };
layout(std430, binding = 2) buffer FirstMoments { float first_moments[]; };
layout(std430, binding = 3) buffer SecondMoments { float second_moments[]; };
layout(std430, binding = 4) readonly buffer ActiveBlocks { uint active_blocks[]; };

void main() {
  uint i = slaim_global_index();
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
  float m_hat = m / p.bias_correction1;
  float v_hat = v / p.bias_correction2;
  parameters[i] = w - learning_rate * m_hat / (sqrt(v_hat) + p.epsilon);
}
