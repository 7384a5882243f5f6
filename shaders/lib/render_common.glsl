#ifndef SLAIM_RENDER_COMMON_GLSL
#define SLAIM_RENDER_COMMON_GLSL

// 1 + tanh(y), accurate where tanh(y) is close to -1.
float one_plus_tanh(float y) { return 2.0 / (1.0 + exp(-2.0 * y)); }

#endif
