#version 450
#extension GL_GOOGLE_include_directive : require
// Turns an item count computed on the device into indirect-dispatch group counts, folded
// into 2-D like Recorder::dispatch_items, so no count is read back to the host.
#include "common.glsl"
#include "primitives.h"

layout(push_constant) uniform Push { DispatchArgsPush p; };
layout(std430, binding = 0) readonly buffer Counts { uint counts[]; };
layout(std430, binding = 1) writeonly buffer Args { uint args[3]; };

void main() {
  if (gl_GlobalInvocationID.x != 0) return;
  uint groups = (counts[p.count_index] + p.items_per_group - 1) / p.items_per_group;
  uint x = min(max(groups, 1u), p.max_groups_x);
  uint y = (groups + x - 1) / x;
  args[0] = groups == 0 ? 0u : x;
  args[1] = groups == 0 ? 0u : y;
  args[2] = 1u;
}
