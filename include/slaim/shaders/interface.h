// Shared by C++ and GLSL: push-constant structs and binding indices are declared once here
// (and in the module headers that include this one) so host and shader cannot drift apart.
#ifndef SLAIM_SHADERS_INTERFACE_H
#define SLAIM_SHADERS_INTERFACE_H

#ifdef __cplusplus
#include <cstdint>
#define SLAIM_SHADER_NAMESPACE_BEGIN namespace slaim::shaders { using uint = std::uint32_t;
#define SLAIM_SHADER_NAMESPACE_END }
// Push constants travel as raw bytes: every struct is whole 4-byte words and fits the
// 128 bytes that every Vulkan device guarantees.
#define SLAIM_CHECK_PUSH(T) \
  static_assert(sizeof(T) % 4 == 0 && sizeof(T) <= 128, #T " must be whole 4-byte words and at most 128 bytes");
#else
#define SLAIM_SHADER_NAMESPACE_BEGIN
#define SLAIM_SHADER_NAMESPACE_END
#define SLAIM_CHECK_PUSH(T)
#endif

#endif
