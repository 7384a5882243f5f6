#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "slaim/gpu/vulkan_api.hpp"

namespace slaim::gpu {

class Context;

enum class BindingType { Storage, Uniform, UniformTexel, StorageTexel };

// A compute pipeline's shape. Specialisation constant 0 is the workgroup size along x
// (shaders declare `layout(local_size_x_id = 0) in;`); `specialization[i]` sets id i+1.
struct KernelDesc {
  std::string shader;  // embedded variant name
  std::vector<BindingType> bindings;
  uint32_t push_constant_bytes = 0;
  uint32_t local_size_x = 64;
  std::vector<uint32_t> specialization;

  std::string cache_key() const;
};

class Kernel {
 public:
  Kernel(Context& context, const KernelDesc& desc);
  ~Kernel();
  Kernel(const Kernel&) = delete;
  Kernel& operator=(const Kernel&) = delete;

  const KernelDesc& desc() const { return desc_; }
  VkPipeline pipeline() const { return pipeline_; }
  VkPipelineLayout layout() const { return layout_; }
  VkDescriptorSetLayout set_layout() const { return set_layout_; }
  uint32_t local_size_x() const { return desc_.local_size_x; }

 private:
  Context& context_;
  KernelDesc desc_;
  VkShaderModule module_ = VK_NULL_HANDLE;
  VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
  VkPipelineLayout layout_ = VK_NULL_HANDLE;
  VkPipeline pipeline_ = VK_NULL_HANDLE;
};

// The SPIR-V of an embedded shader variant; throws naming the variant if unknown.
std::vector<uint32_t> embedded_spirv(const std::string& name);
std::vector<std::string> embedded_shader_names();

}  // namespace slaim::gpu
