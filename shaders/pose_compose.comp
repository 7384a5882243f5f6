#version 450
#extension GL_GOOGLE_include_directive : require
// Effective camera-to-world pose per frame slot: R = Exp(omega) R0, t = t0 + tau, and the
// left Jacobian of Exp at omega, which maps left-perturbation gradients to d/d(omega).
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { PoseComposePush p; };
layout(std430, binding = 0) readonly buffer Base { vec4 base[]; };
layout(std430, binding = 1) readonly buffer Offsets { float offsets[]; };
layout(std430, binding = 2) writeonly buffer States { vec4 states[]; };

mat3 hat(vec3 w) { return mat3(0.0, w.z, -w.y, -w.z, 0.0, w.x, w.y, -w.x, 0.0); }

void main() {
  uint slot = slaim_global_index();
  if (slot >= p.slot_count) return;
  vec3 omega = vec3(offsets[6 * slot], offsets[6 * slot + 1], offsets[6 * slot + 2]);
  vec3 tau = vec3(offsets[6 * slot + 3], offsets[6 * slot + 4], offsets[6 * slot + 5]);
  float theta = length(omega);
  mat3 W = hat(omega);
  mat3 W2 = W * W;
  float a, b, c;  // sin(t)/t, (1-cos t)/t^2, (t - sin t)/t^3 with series near zero
  if (theta < 1e-3) {
    float t2 = theta * theta;
    a = 1.0 - t2 / 6.0;
    b = 0.5 - t2 / 24.0;
    c = 1.0 / 6.0 - t2 / 120.0;
  } else {
    a = sin(theta) / theta;
    b = (1.0 - cos(theta)) / (theta * theta);
    c = (theta - sin(theta)) / (theta * theta * theta);
  }
  mat3 exp_w = mat3(1.0) + a * W + b * W2;
  mat3 left_jacobian = mat3(1.0) + b * W + c * W2;
  // Rows of R0 and t0 are stored as vec4(row, t).
  mat3 r0 = transpose(mat3(base[3 * slot].xyz, base[3 * slot + 1].xyz, base[3 * slot + 2].xyz));
  vec3 t0 = vec3(base[3 * slot].w, base[3 * slot + 1].w, base[3 * slot + 2].w);
  mat3 r = exp_w * r0;
  vec3 t = t0 + tau;
  for (int i = 0; i < 3; ++i) {
    states[6 * slot + i] = vec4(r[0][i], r[1][i], r[2][i], t[i]);
    states[6 * slot + 3 + i] = vec4(left_jacobian[0][i], left_jacobian[1][i], left_jacobian[2][i], 0.0);
  }
}
