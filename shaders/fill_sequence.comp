#version 450
#extension GL_GOOGLE_include_directive : require
// out[i] = first + i for every i below a count that lives on the device; dispatched
// indirectly with group counts from dispatch_args.comp.
#include "common.glsl"
#include "primitives.h"

layout(push_constant) uniform Push { FillSequencePush p; };
layout(std430, binding = 0) readonly buffer Counts { uint counts[]; };
layout(std430, binding = 1) writeonly buffer Output { uint sequence[]; };

void main() {
  uint i = slaim_global_index();
  if (i >= counts[p.count_index]) return;
  sequence[i] = p.first + i;
}
