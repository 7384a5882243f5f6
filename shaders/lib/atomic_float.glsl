#ifndef SLAIM_ATOMIC_FLOAT_GLSL
#define SLAIM_ATOMIC_FLOAT_GLSL
// Float scatter-add: native atomics where the device has VK_EXT_shader_atomic_float,
// a compare-and-swap loop on the bit pattern elsewhere. Accumulator buffers are declared
// with element type SLAIM_ATOMIC_FLOAT and read with slaim_atomic_value().

#ifdef SLAIM_FLOAT_ATOMICS
#define SLAIM_ATOMIC_FLOAT float
#define slaim_atomic_value(x) (x)
#define slaim_atomic_add(target, value) atomicAdd(target, value)
#else
#define SLAIM_ATOMIC_FLOAT uint
#define slaim_atomic_value(x) uintBitsToFloat(x)
#define slaim_atomic_add(target, value)                                                     \
  {                                                                                         \
    float slaim_addend = (value);                                                           \
    uint slaim_expected = (target);                                                         \
    for (;;) {                                                                              \
      uint slaim_desired = floatBitsToUint(uintBitsToFloat(slaim_expected) + slaim_addend); \
      uint slaim_seen = atomicCompSwap(target, slaim_expected, slaim_desired);              \
      if (slaim_seen == slaim_expected) break;                                              \
      slaim_expected = slaim_seen;                                                          \
    }                                                                                       \
  }
#endif

#endif
