#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>

#include "slaim/gpu/vulkan_api.hpp"

namespace slaim::gpu {

// Where a call was made, as std::source_location gives it; slaim's own because clang before 15
// (Debian 12's clang 14 builds the fuzz targets, tools/fuzz.sh) lacks the builtin behind
// std::source_location::current().
struct SourceLocation {
  const char* file = "";
  uint32_t line_number = 0;
  static constexpr SourceLocation current(const char* file = __builtin_FILE(), uint32_t line = __builtin_LINE()) {
    return {file, line};
  }
  const char* file_name() const { return file; }
  uint32_t line() const { return line_number; }
};

const char* to_string(VkResult result);

// A failed Vulkan call: carries the result and where it happened.
class VulkanError : public std::runtime_error {
 public:
  VulkanError(VkResult result, const std::string& what_failed, SourceLocation where);
  VkResult result() const { return result_; }

 private:
  VkResult result_;
};

// The device cannot do what slaim needs (missing feature, no device, no loader).
class UnsupportedError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline void check(VkResult result, const char* what_failed,
                  SourceLocation where = SourceLocation::current()) {
  if (result != VK_SUCCESS) throw VulkanError(result, what_failed, where);
}

}  // namespace slaim::gpu

#define SLAIM_VK_CHECK(expr) ::slaim::gpu::check((expr), #expr)
