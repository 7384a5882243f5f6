#version 450
#extension GL_GOOGLE_include_directive : require
// Pixel + pose + intrinsics -> a unit-cube ray parametrised by depth z along the camera
// axis, clipped to the cube, to [z_near, z_far] and to the band around a measured depth (or,
// marching the whole ray, to the band behind it).
#include "common.glsl"
#include "render.h"

layout(push_constant) uniform Push { RaysPush p; };
layout(std430, binding = 0) readonly buffer Requests { vec4 requests[]; };
layout(std430, binding = 1) readonly buffer Poses { vec4 poses[]; };
layout(std430, binding = 2) writeonly buffer Rays { vec4 rays[]; };

void main() {
  uint ray = slaim_global_index();
  if (ray >= p.ray_count) return;
  vec4 request = requests[ray];
  uint slot = floatBitsToUint(request.z);
  vec3 camera = vec3((request.x - p.cx) / p.fx, (request.y - p.cy) / p.fy, 1.0);
  vec4 r0 = poses[6 * slot], r1 = poses[6 * slot + 1], r2 = poses[6 * slot + 2];
  vec3 direction = vec3(dot(r0.xyz, camera), dot(r1.xyz, camera), dot(r2.xyz, camera));
  vec3 origin = vec3(r0.w, r1.w, r2.w);
  vec3 box_min = vec3(p.box_min_x, p.box_min_y, p.box_min_z);
  vec3 o = (origin - box_min) * p.inverse_side;
  vec3 d = direction * p.inverse_side;
  float z0 = p.z_near, z1 = p.z_far;
  // Near a measured surface is where the losses act; a fixed sample budget spent on grazing
  // rays through dilated occupancy in front of it would never reach the surface.
  if (p.depth_band > 0.0 && request.w > 0.0) {
    z0 = max(z0, request.w - p.depth_band);
    z1 = min(z1, request.w + p.depth_band);
  } else if (p.depth_band_behind > 0.0 && request.w > 0.0) {
    z1 = min(z1, request.w + p.depth_band_behind);
  }
  for (int axis = 0; axis < 3; ++axis) {
    if (abs(d[axis]) < 1e-12) {
      if (o[axis] < 0.0 || o[axis] > 1.0) z1 = -1.0;
      continue;
    }
    float a = (0.0 - o[axis]) / d[axis], b = (1.0 - o[axis]) / d[axis];
    z0 = max(z0, min(a, b));
    z1 = min(z1, max(a, b));
  }
  rays[2 * ray] = vec4(o, z0);
  rays[2 * ray + 1] = vec4(d, z1);
}
