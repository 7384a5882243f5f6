#pragma once
#include <source_location>
#include <stdexcept>
#include <string>

#include "slaim/gpu/vulkan_api.hpp"

namespace slaim::gpu {

const char* to_string(VkResult result);

// A failed Vulkan call: carries the result and where it happened.
class VulkanError : public std::runtime_error {
 public:
  VulkanError(VkResult result, const std::string& what_failed, std::source_location where);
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
                  std::source_location where = std::source_location::current()) {
  if (result != VK_SUCCESS) throw VulkanError(result, what_failed, where);
}

}  // namespace slaim::gpu

#define SLAIM_VK_CHECK(expr) ::slaim::gpu::check((expr), #expr)
