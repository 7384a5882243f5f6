#version 450
#extension GL_GOOGLE_include_directive : require
// One level of a frame's Gaussian pyramid (the rule of loss::reduce_level, its reference).
#include "common.glsl"
#include "frames.h"

layout(push_constant) uniform Push { PyramidReducePush p; };
layout(std430, binding = 0) readonly buffer Finer { vec4 finer[]; };
layout(std430, binding = 1) writeonly buffer Coarser { vec4 coarser[]; };

int reflect101(int i, int n) {
  if (n == 1) return 0;
  while (i < 0 || i >= n) i = i < 0 ? -i : 2 * n - 2 - i;
  return i;
}

const float kTaps[5] = float[5](1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0);

void main() {
  uint index = slaim_global_index();
  if (index >= p.width_out * p.height_out) return;
  int x = int(index % p.width_out), y = int(index / p.width_out);
  int w = int(p.width_in), h = int(p.height_in);
  vec3 colour = vec3(0.0);
  float values[25];
  uint n = 0;
  for (int i = 0; i < 5; ++i) {
    int sy = 2 * y + i - 2;
    int ry = reflect101(sy, h);
    for (int j = 0; j < 5; ++j) {
      int sx = 2 * x + j - 2;
      colour += (kTaps[i] * kTaps[j]) * finer[ry * w + reflect101(sx, w)].rgb;
      if (sy < 0 || sy >= h || sx < 0 || sx >= w) continue;
      float d = finer[sy * w + sx].w;
      if (!(d > 0.0)) continue;
      // Insertion keeps the values sorted; equal values are interchangeable here.
      uint at = n;
      while (at > 0 && values[at - 1] > d) {
        values[at] = values[at - 1];
        --at;
      }
      values[at] = d;
      ++n;
    }
  }
  coarser[index] = vec4(colour, n == 0 ? 0.0 : values[(n - 1) / 2]);
}
