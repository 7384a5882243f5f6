#include "slaim/gpu/error.hpp"

#include <filesystem>

namespace slaim::gpu {

const char* to_string(VkResult result) {
  switch (result) {
#define SLAIM_CASE(r) \
  case r:             \
    return #r;
    SLAIM_CASE(VK_SUCCESS)
    SLAIM_CASE(VK_NOT_READY)
    SLAIM_CASE(VK_TIMEOUT)
    SLAIM_CASE(VK_INCOMPLETE)
    SLAIM_CASE(VK_ERROR_OUT_OF_HOST_MEMORY)
    SLAIM_CASE(VK_ERROR_OUT_OF_DEVICE_MEMORY)
    SLAIM_CASE(VK_ERROR_INITIALIZATION_FAILED)
    SLAIM_CASE(VK_ERROR_DEVICE_LOST)
    SLAIM_CASE(VK_ERROR_MEMORY_MAP_FAILED)
    SLAIM_CASE(VK_ERROR_LAYER_NOT_PRESENT)
    SLAIM_CASE(VK_ERROR_EXTENSION_NOT_PRESENT)
    SLAIM_CASE(VK_ERROR_FEATURE_NOT_PRESENT)
    SLAIM_CASE(VK_ERROR_INCOMPATIBLE_DRIVER)
    SLAIM_CASE(VK_ERROR_TOO_MANY_OBJECTS)
    SLAIM_CASE(VK_ERROR_FORMAT_NOT_SUPPORTED)
    SLAIM_CASE(VK_ERROR_FRAGMENTED_POOL)
    SLAIM_CASE(VK_ERROR_OUT_OF_POOL_MEMORY)
    SLAIM_CASE(VK_ERROR_INVALID_SHADER_NV)
#undef SLAIM_CASE
    default:
      return "VK_ERROR_UNKNOWN";
  }
}

namespace {
std::string describe(VkResult result, const std::string& what_failed, SourceLocation where) {
  std::string text = what_failed + " failed with " + to_string(result) + " (" +
                     std::filesystem::path(where.file_name()).filename().string() + ":" +
                     std::to_string(where.line()) + ")";
  if (result == VK_ERROR_OUT_OF_DEVICE_MEMORY || result == VK_ERROR_OUT_OF_HOST_MEMORY)
    text += ": the device is out of memory; reduce the ray batch, the hash table size or the keyframe budget";
  if (result == VK_ERROR_DEVICE_LOST) text += ": the device was lost (driver reset or a kernel ran too long)";
  return text;
}
}  // namespace

VulkanError::VulkanError(VkResult result, const std::string& what_failed, SourceLocation where)
    : std::runtime_error(describe(result, what_failed, where)), result_(result) {}

}  // namespace slaim::gpu
