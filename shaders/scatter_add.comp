#version 450
#extension GL_GOOGLE_include_directive : require
//! variant scatter_add_native -DSLAIM_FLOAT_ATOMICS
//! variant scatter_add_cas
#ifdef SLAIM_FLOAT_ATOMICS
#extension GL_EXT_shader_atomic_float : require
#endif
// accumulators[targets[i]] += values[i], the scatter pattern of hash-grid gradients.
#include "common.glsl"
#include "atomic_float.glsl"
#include "primitives.h"

layout(push_constant) uniform Push { ScatterAddPush p; };
layout(std430, binding = 0) readonly buffer Values { float values[]; };
layout(std430, binding = 1) readonly buffer Targets { uint targets[]; };
layout(std430, binding = 2) buffer Accumulators { SLAIM_ATOMIC_FLOAT accumulators[]; };

void main() {
  uint i = slaim_global_index();
  if (i >= p.count) return;
  slaim_atomic_add(accumulators[targets[i]], values[i]);
}
