#include "slaim/gpu/kernel.hpp"

#include <span>
#include <stdexcept>
#include <string_view>
#include <utility>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/error.hpp"

namespace slaim::gpu {
namespace detail {
extern const std::pair<std::string_view, std::span<const uint32_t>> kEmbeddedShaders[];
extern const std::size_t kEmbeddedShaderCount;
}  // namespace detail

std::vector<uint32_t> embedded_spirv(const std::string& name) {
  for (std::size_t i = 0; i < detail::kEmbeddedShaderCount; ++i) {
    const auto& [shader, words] = detail::kEmbeddedShaders[i];
    if (shader == name) return {words.begin(), words.end()};
  }
  throw std::invalid_argument("no embedded shader named '" + name + "'");
}

std::vector<std::string> embedded_shader_names() {
  std::vector<std::string> names;
  for (std::size_t i = 0; i < detail::kEmbeddedShaderCount; ++i)
    names.emplace_back(detail::kEmbeddedShaders[i].first);
  return names;
}

std::string KernelDesc::cache_key() const {
  std::string key = shader + "|" + std::to_string(push_constant_bytes) + "|" + std::to_string(local_size_x) + "|";
  for (BindingType b : bindings) key += std::to_string(static_cast<int>(b));
  key += "|";
  for (uint32_t s : specialization) key += std::to_string(s) + ",";
  return key;
}

namespace {
VkDescriptorType descriptor_type(BindingType type) {
  switch (type) {
    case BindingType::Storage: return VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    case BindingType::Uniform: return VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER;
    case BindingType::UniformTexel: return VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER;
    case BindingType::StorageTexel: return VK_DESCRIPTOR_TYPE_STORAGE_TEXEL_BUFFER;
  }
  return VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
}
}  // namespace

Kernel::Kernel(Context& context, const KernelDesc& desc) : context_(context), desc_(desc) {
  const VulkanFunctions& vk = context.vk();
  const Capabilities& caps = context.caps();
  if (desc.push_constant_bytes > caps.max_push_constant_bytes)
    throw UnsupportedError("kernel '" + desc.shader + "' needs " + std::to_string(desc.push_constant_bytes) +
                           " bytes of push constants; the device allows " + std::to_string(caps.max_push_constant_bytes));
  if (desc.local_size_x == 0 || desc.local_size_x > caps.max_workgroup_invocations)
    throw UnsupportedError("kernel '" + desc.shader + "' asks for workgroups of " + std::to_string(desc.local_size_x) +
                           "; the device allows " + std::to_string(caps.max_workgroup_invocations));
  std::vector<uint32_t> spirv = embedded_spirv(desc.shader);
  VkShaderModuleCreateInfo module_info{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
  module_info.codeSize = spirv.size() * sizeof(uint32_t);
  module_info.pCode = spirv.data();
  SLAIM_VK_CHECK(vk.vkCreateShaderModule(context.device(), &module_info, nullptr, &module_));

  std::vector<VkDescriptorSetLayoutBinding> bindings;
  for (uint32_t i = 0; i < desc.bindings.size(); ++i) {
    VkDescriptorSetLayoutBinding binding{};
    binding.binding = i;
    binding.descriptorType = descriptor_type(desc.bindings[i]);
    binding.descriptorCount = 1;
    binding.stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
    bindings.push_back(binding);
  }
  VkDescriptorSetLayoutCreateInfo set_info{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  set_info.bindingCount = static_cast<uint32_t>(bindings.size());
  set_info.pBindings = bindings.data();
  SLAIM_VK_CHECK(vk.vkCreateDescriptorSetLayout(context.device(), &set_info, nullptr, &set_layout_));

  VkPushConstantRange push{VK_SHADER_STAGE_COMPUTE_BIT, 0, desc.push_constant_bytes};
  VkPipelineLayoutCreateInfo layout_info{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  layout_info.setLayoutCount = 1;
  layout_info.pSetLayouts = &set_layout_;
  layout_info.pushConstantRangeCount = desc.push_constant_bytes ? 1 : 0;
  layout_info.pPushConstantRanges = &push;
  SLAIM_VK_CHECK(vk.vkCreatePipelineLayout(context.device(), &layout_info, nullptr, &layout_));

  std::vector<uint32_t> constants{desc.local_size_x};
  constants.insert(constants.end(), desc.specialization.begin(), desc.specialization.end());
  std::vector<VkSpecializationMapEntry> entries;
  for (uint32_t i = 0; i < constants.size(); ++i)
    entries.push_back({i, static_cast<uint32_t>(i * sizeof(uint32_t)), sizeof(uint32_t)});
  VkSpecializationInfo specialization{static_cast<uint32_t>(entries.size()), entries.data(),
                                      constants.size() * sizeof(uint32_t), constants.data()};
  VkComputePipelineCreateInfo pipeline_info{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
  pipeline_info.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO};
  pipeline_info.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  pipeline_info.stage.module = module_;
  pipeline_info.stage.pName = "main";
  pipeline_info.stage.pSpecializationInfo = &specialization;
  pipeline_info.layout = layout_;
  SLAIM_VK_CHECK(vk.vkCreateComputePipelines(context.device(), VK_NULL_HANDLE, 1, &pipeline_info, nullptr, &pipeline_));
}

Kernel::~Kernel() {
  const VulkanFunctions& vk = context_.vk();
  if (pipeline_) vk.vkDestroyPipeline(context_.device(), pipeline_, nullptr);
  if (layout_) vk.vkDestroyPipelineLayout(context_.device(), layout_, nullptr);
  if (set_layout_) vk.vkDestroyDescriptorSetLayout(context_.device(), set_layout_, nullptr);
  if (module_) vk.vkDestroyShaderModule(context_.device(), module_, nullptr);
}

}  // namespace slaim::gpu
