#version 450
#extension GL_GOOGLE_include_directive : require
// One pyramid level of depth: the lower median of the valid cells of a 5x5 window at stride
// 2 (invalid depth ignored, as for the ground-truth pyramid). The chosen cell's source ray is
// carried along so the gradient reaches exactly that ray.
#include "common.glsl"
#include "loss.h"

layout(push_constant) uniform Push { DepthReducePush p; };
layout(std430, binding = 0) readonly buffer Input { vec4 cells_in[]; };
layout(std430, binding = 1) writeonly buffer Output { vec4 cells_out[]; };

void main() {
  uint index = slaim_global_index();
  uint per_patch = p.side_out * p.side_out;
  if (index >= p.patch_count * per_patch) return;
  uint patch_index = index / per_patch, local = index % per_patch;
  uint row = local / p.side_out, col = local % p.side_out;
  float values[25];
  uint sources[25];
  uint n = 0;
  for (uint i = 0; i < 5; ++i) {
    for (uint j = 0; j < 5; ++j) {
      vec4 cell = cells_in[patch_index * p.side_in * p.side_in + (2 * row + i) * p.side_in + 2 * col + j];
      if (cell.z <= 0.0) continue;
      // Insertion keeps values sorted; ties keep window order, as the host reference does.
      uint at = n;
      while (at > 0 && values[at - 1] > cell.x) {
        values[at] = values[at - 1];
        sources[at] = sources[at - 1];
        --at;
      }
      values[at] = cell.x;
      sources[at] = floatBitsToUint(cell.y);
      ++n;
    }
  }
  if (n == 0) {
    cells_out[index] = vec4(0.0);
    return;
  }
  uint m = (n - 1) / 2;
  cells_out[index] = vec4(values[m], uintBitsToFloat(sources[m]), 1.0, 0.0);
}
