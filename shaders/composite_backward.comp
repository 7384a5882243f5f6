#version 450
#extension GL_GOOGLE_include_directive : require
// Gradients of colour, depth and the KL regulariser with respect to each sample's density
// and colour. With g_k = dL/dw_k:
//   dL/dsigma_k = dt_k (T_{k+1} g_k - sum_{j>k} w_j g_j),  dL/dc_k = w_k dL/dC.
// The KL target is normalised over the ray's samples (its discrete sum), as the authors do.
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { CompositeBackwardPush p; };
layout(std430, binding = 0) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 1) readonly buffer Density { float density[]; };
layout(std430, binding = 2) readonly buffer Colour { vec4 rgb[]; };
layout(std430, binding = 3) readonly buffer Samples { vec4 samples[]; };
layout(std430, binding = 4) readonly buffer Weights { float weights[]; };
layout(std430, binding = 5) readonly buffer Requests { vec4 requests[]; };
layout(std430, binding = 6) readonly buffer GradColour { vec4 grad_colour[]; };
layout(std430, binding = 7) readonly buffer GradDepth { float grad_depth[]; };
layout(std430, binding = 8) writeonly buffer GradDensity { float grad_density[]; };
layout(std430, binding = 9) writeonly buffer GradRgb { vec4 grad_rgb[]; };
layout(std430, binding = 10) writeonly buffer KlLoss { float kl_loss[]; };
layout(std430, binding = 11) readonly buffer SampleDt { float sample_dt[]; };
layout(std430, binding = 12) readonly buffer Multiplicity { uint multiplicity[]; };
// The batch's counts, written by whoever made the batch (host upload or device sampler).
layout(std430, binding = 13) readonly buffer BatchCounts { uint valid_depth_patches; uint valid_depth_positions; };

#include "render_common.glsl"

float target_weight(float z, float depth) {
  if (p.target == SLAIM_KL_TARGET_SECH2) {
    float center = (depth - p.sharpness * p.sigma * p.sigma * p.integral_a) / (p.sharpness * p.sigma * p.integral_b);
    float y = (z - center) / p.sigma;
    if (abs(y) > p.support) return 0.0;
    float c = cosh(y);
    float exponent = -p.sharpness * p.sigma * (one_plus_tanh(y) - one_plus_tanh(-center / p.sigma));
    return p.sharpness / (c * c) * exp(exponent);
  }
  if (p.target == SLAIM_KL_TARGET_GAUSSIAN) {
    float y = (z - depth) / p.sigma;
    if (abs(y) > p.support) return 0.0;
    return exp(-0.5 * y * y);
  }
  return 0.0;
}

void main() {
  uint ray = slaim_global_index();
  if (ray >= p.ray_count) return;
  uint begin = offsets[ray], end = offsets[ray + 1];
  vec3 g_colour = grad_colour[ray].rgb;
  float g_depth = grad_depth[ray];
  float measured = requests[ray].w;
  // A ray shared by m patch-major positions carries the KL of all m.
  float kl_scale = valid_depth_positions > 0u ? p.kl_weight / float(valid_depth_positions) * float(multiplicity[ray]) : 0.0;
  bool use_kl = p.target != SLAIM_KL_TARGET_NONE && measured > 0.0 && kl_scale > 0.0;

  float target_sum = 0.0;
  if (use_kl)
    for (uint k = begin; k < end; ++k) target_sum += target_weight(samples[k].w, measured);
  use_kl = use_kl && target_sum > 0.0;

  float total = 0.0, kl = 0.0;
  for (uint k = begin; k < end; ++k) {
    float w = weights[k];
    float g = dot(g_colour, rgb[k].rgb) + g_depth * samples[k].w;
    if (use_kl) {
      float target = target_weight(samples[k].w, measured) / target_sum;
      kl -= target * log(w + p.log_epsilon);
      g -= kl_scale * target / (w + p.log_epsilon);
    }
    total += w * g;
  }
  kl_loss[ray] = use_kl ? kl * kl_scale : 0.0;

  // Second walk: the suffix sum is the total minus the running prefix.
  float transmittance = 1.0, prefix = 0.0;
  for (uint k = begin; k < end; ++k) {
    float w = weights[k];
    // Samples past the forward pass's early stop did not contribute: zero gradient.
    if (transmittance < p.transmittance_floor) {
      grad_density[k] = 0.0;
      grad_rgb[k] = vec4(0.0);
      continue;
    }
    float g = dot(g_colour, rgb[k].rgb) + g_depth * samples[k].w;
    if (use_kl) g -= kl_scale * (target_weight(samples[k].w, measured) / target_sum) / (w + p.log_epsilon);
    float dt = sample_dt[k];
    float next_transmittance = transmittance * exp(-density[k] * dt);  // as in the forward pass
    prefix += w * g;
    grad_density[k] = dt * (next_transmittance * g - (total - prefix));
    grad_rgb[k] = vec4(w * g_colour, 0.0);
    transmittance = next_transmittance;
  }
}
