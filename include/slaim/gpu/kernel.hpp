#pragma once
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "slaim/gpu/handle.hpp"
#include "slaim/gpu/vulkan_api.hpp"

namespace slaim::gpu {

class Context;

enum class BindingType { Storage, Uniform, UniformTexel, StorageTexel };

// What a shader declares, read from its SPIR-V, so that no call site restates it.
struct ShaderInterface {
  std::vector<BindingType> bindings;  // descriptor set 0, by binding index (dense from 0)
  uint32_t push_constant_bytes = 0;   // 0: no push-constant block
  // Byte offset of every scalar and vector of the push-constant block in declaration order,
  // nested structs flattened.
  std::vector<uint32_t> push_constant_offsets;
  std::vector<uint32_t> specialization_ids;  // every constant_id the shader declares
};

// Throws std::logic_error naming the shader for what slaim cannot bind (other descriptor
// sets, images, samplers, arrays of descriptors, gaps in the binding indices).
ShaderInterface reflect_shader(std::span<const uint32_t> spirv, const std::string& shader);

struct SpecializationConstant {
  uint32_t id;  // SLAIM_*_SPEC_* from the shared shader headers
  uint32_t value;
};

// A compute pipeline's shape. The workgroup size along x is the specialisation constant
// SLAIM_SPEC_LOCAL_SIZE_X (every shader declares `layout(local_size_x_id = ...) in;`).
struct KernelDesc {
  std::string shader;  // embedded variant name
  uint32_t local_size_x = 64;
  std::vector<SpecializationConstant> specialization;

  std::string cache_key() const;
};

class Kernel {
 public:
  // `push_constant_bytes` is the size of the host's push struct; it must equal the shader's
  // push-constant block exactly.
  Kernel(Context& context, const KernelDesc& desc, uint32_t push_constant_bytes);

  const KernelDesc& desc() const { return desc_; }
  const std::string& name() const { return desc_.shader; }
  const ShaderInterface& shader_interface() const { return shader_interface_; }
  VkPipeline pipeline() const { return pipeline_.get(); }
  VkPipelineLayout layout() const { return layout_.get(); }
  VkDescriptorSetLayout set_layout() const { return set_layout_.get(); }
  uint32_t local_size_x() const { return desc_.local_size_x; }

 private:
  KernelDesc desc_;
  ShaderInterface shader_interface_;
  Owned<VkShaderModule> module_;
  Owned<VkDescriptorSetLayout> set_layout_;
  Owned<VkPipelineLayout> layout_;
  Owned<VkPipeline> pipeline_;
};

// A pipeline together with the push-constant struct its shader reads, obtained once from
// Context::kernel<Push>() and kept by the module that dispatches it; the recorder accepts
// only that struct for it.
template <class Push>
class KernelRef {
 public:
  KernelRef() = default;
  explicit KernelRef(const Kernel& kernel) : kernel_(&kernel) {}
  const Kernel& operator*() const { return *kernel_; }
  const Kernel* operator->() const { return kernel_; }
  explicit operator bool() const { return kernel_ != nullptr; }

 private:
  const Kernel* kernel_ = nullptr;
};

// The SPIR-V of an embedded shader variant; throws naming the variant if unknown.
std::vector<uint32_t> embedded_spirv(const std::string& name);
std::vector<std::string> embedded_shader_names();

}  // namespace slaim::gpu
