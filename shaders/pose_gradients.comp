#version 450
#extension GL_GOOGLE_include_directive : require
//! variant pose_ray_gradients -DPER_RAY
//! variant pose_reduce
// Camera-pose gradients. Per ray: a sample at x = o + z d (metres) has dL/dx from the field,
// so dL/do = sum g and dL/dd = sum z g; a left rotation perturbation delta moves d by
// delta x d, giving d x dL/dd. Per slot: a deterministic tree sum over the slot's rays, then
// J_l(omega)^T maps the left-perturbation gradient to d/d(omega); added to the accumulators.
#include "common.glsl"
#include "render.h"

#ifdef PER_RAY
layout(push_constant) uniform Push { PoseRayPush p; };
layout(std430, binding = 0) readonly buffer Rays { vec4 rays[]; };
layout(std430, binding = 1) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 2) readonly buffer Samples { vec4 samples[]; };
layout(std430, binding = 3) readonly buffer PositionGrad { vec4 position_grad[]; };
layout(std430, binding = 4) writeonly buffer RayGrad { vec4 ray_grad[]; };
layout(std430, binding = 5) readonly buffer LiveCounts { uint live_counts[]; };

void main() {
  uint ray = slaim_global_index();
  if (ray >= p.ray_count) return;
  vec3 g_origin = vec3(0.0), g_direction = vec3(0.0);
  // The compacted backward pass writes no position gradient past a ray's live samples.
  for (uint k = offsets[ray]; k < offsets[ray] + live_counts[ray]; ++k) {
    vec3 g = position_grad[k].xyz * p.inverse_side;  // unit-cube gradient -> per metre
    g_origin += g;
    g_direction += samples[k].w * g;
  }
  vec3 direction = rays[2 * ray + 1].xyz / p.inverse_side;
  ray_grad[2 * ray] = vec4(cross(direction, g_direction), 0.0);
  ray_grad[2 * ray + 1] = vec4(g_origin, 0.0);
}
#else
layout(push_constant) uniform Push { PoseReducePush p; };
layout(std430, binding = 0) readonly buffer RayGrad { vec4 ray_grad[]; };
layout(std430, binding = 1) readonly buffer Ranges { uvec2 ranges[]; };
layout(std430, binding = 2) readonly buffer Poses { vec4 poses[]; };
layout(std430, binding = 3) buffer OffsetGrad { float offset_grad[]; };

shared vec3 tree_rotation[gl_WorkGroupSize.x];
shared vec3 tree_translation[gl_WorkGroupSize.x];

void main() {
  uint slot = slaim_group_index();
  uint local = gl_LocalInvocationID.x;
  if (slot >= p.slot_count) return;  // uniform per workgroup
  uvec2 range = ranges[slot];
  vec3 rotation = vec3(0.0), translation = vec3(0.0);
  for (uint r = range.x + local; r < range.y; r += gl_WorkGroupSize.x) {
    rotation += ray_grad[2 * r].xyz;
    translation += ray_grad[2 * r + 1].xyz;
  }
  tree_rotation[local] = rotation;
  tree_translation[local] = translation;
  barrier();
  for (uint stride = gl_WorkGroupSize.x / 2; stride > 0; stride /= 2) {
    if (local < stride) {
      tree_rotation[local] += tree_rotation[local + stride];
      tree_translation[local] += tree_translation[local + stride];
    }
    barrier();
  }
  if (local == 0) {
    vec3 g = tree_rotation[0];
    // J_l rows are stored in pose states 3..5; J_l^T g = sum_i row_i * g_i.
    vec3 g_omega = poses[6 * slot + 3].xyz * g.x + poses[6 * slot + 4].xyz * g.y + poses[6 * slot + 5].xyz * g.z;
    for (int i = 0; i < 3; ++i) {
      offset_grad[6 * slot + i] += g_omega[i];
      offset_grad[6 * slot + 3 + i] += tree_translation[0][i];
    }
  }
}
#endif
