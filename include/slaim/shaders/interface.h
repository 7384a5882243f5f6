// Shared by C++ and GLSL: push-constant structs, specialisation-constant ids and enum codes
// are declared once here (and in the module headers that include this one) so host and
// shader cannot drift apart. Binding types are not declared: they are read from each
// shader's SPIR-V when its pipeline is built.
#ifndef SLAIM_SHADERS_INTERFACE_H
#define SLAIM_SHADERS_INTERFACE_H

// Specialisation constant of every kernel: the workgroup size along x (lib/common.glsl).
#define SLAIM_SPEC_LOCAL_SIZE_X 0

#ifdef __cplusplus
#include <cstddef>
#include <cstdint>
#define SLAIM_SHADER_NAMESPACE_BEGIN namespace slaim::shaders { using uint = std::uint32_t;
#define SLAIM_SHADER_NAMESPACE_END }

// SLAIM_CHECK_PUSH(T, (m0, m1, ...)) lists every member of a push-constant struct in order.
// Push constants travel as raw bytes, and every struct is made of 4-byte scalars, so member
// i must sit at byte 4 * i and the struct must be exactly 4 bytes per member (no padding, no
// member left out) and fit the 128 bytes every Vulkan device guarantees. The kernel checks
// the size again against the shader's block when its pipeline is built.
#define SLAIM_CHECK_PUSH(T, MEMBERS) SLAIM_PUSH_LAYOUT_(T, SLAIM_PUSH_UNPAREN_ MEMBERS)
#define SLAIM_PUSH_UNPAREN_(...) __VA_ARGS__
#define SLAIM_PUSH_LAYOUT_(T, ...)                                                                \
  static_assert(sizeof(T) == 4 * SLAIM_PUSH_COUNT_(__VA_ARGS__), #T " must be 4 bytes per member"); \
  static_assert(sizeof(T) <= 128, #T " must fit 128 bytes of push constants");                     \
  SLAIM_PUSH_CAT_(SLAIM_PUSH_AT_, SLAIM_PUSH_COUNT_(__VA_ARGS__))(T, 0, __VA_ARGS__)
#define SLAIM_PUSH_CAT_(a, b) SLAIM_PUSH_CAT2_(a, b)
#define SLAIM_PUSH_CAT2_(a, b) a##b
#define SLAIM_PUSH_COUNT_(...) \
  SLAIM_PUSH_NTH_(__VA_ARGS__, 24, 23, 22, 21, 20, 19, 18, 17, 16, 15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0)
#define SLAIM_PUSH_NTH_(_1, _2, _3, _4, _5, _6, _7, _8, _9, _10, _11, _12, _13, _14, _15, _16, _17, _18, _19, _20, \
                        _21, _22, _23, _24, N, ...)                                                        \
  N
#define SLAIM_PUSH_MEMBER_(T, i, m) \
  static_assert(offsetof(T, m) == 4 * (i), #T "::" #m " must sit at 4 bytes times its position");
#define SLAIM_PUSH_AT_1(T, i, m) SLAIM_PUSH_MEMBER_(T, i, m)
#define SLAIM_PUSH_AT_2(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_1(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_3(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_2(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_4(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_3(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_5(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_4(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_6(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_5(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_7(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_6(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_8(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_7(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_9(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_8(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_10(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_9(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_11(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_10(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_12(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_11(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_13(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_12(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_14(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_13(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_15(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_14(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_16(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_15(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_17(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_16(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_18(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_17(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_19(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_18(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_20(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_19(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_21(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_20(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_22(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_21(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_23(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_22(T, i + 1, __VA_ARGS__)
#define SLAIM_PUSH_AT_24(T, i, m, ...) SLAIM_PUSH_MEMBER_(T, i, m) SLAIM_PUSH_AT_23(T, i + 1, __VA_ARGS__)
#else
#define SLAIM_SHADER_NAMESPACE_BEGIN
#define SLAIM_SHADER_NAMESPACE_END
#define SLAIM_CHECK_PUSH(T, MEMBERS)
#endif

#endif
