#include "slaim/gpu/kernel.hpp"

#include <algorithm>
#include <map>
#include <optional>
#include <stdexcept>
#include <string_view>
#include <utility>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/error.hpp"
#include "slaim/shaders/interface.h"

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
  std::string key = shader + "|" + std::to_string(local_size_x) + "|";
  for (const SpecializationConstant& s : specialization) key += std::to_string(s.id) + "=" + std::to_string(s.value) + ",";
  return key;
}

namespace {

// The few SPIR-V opcodes, decorations and storage classes the interface of a compute shader
// is made of (SPIR-V specification, section 3).
namespace spv {
constexpr uint32_t kMagic = 0x07230203;
enum Op : uint32_t {
  TypeInt = 21, TypeFloat = 22, TypeVector = 23, TypeMatrix = 24, TypeImage = 25, TypeSampledImage = 27,
  TypeArray = 28, TypeStruct = 30, TypePointer = 32, Constant = 43, Variable = 59, Decorate = 71,
  MemberDecorate = 72,
};
enum Decoration : uint32_t {
  SpecId = 1, BufferBlock = 3, ArrayStride = 6, Binding = 33, DescriptorSet = 34, Offset = 35,
};
enum StorageClass : uint32_t { UniformConstant = 0, Uniform = 2, PushConstant = 9, StorageBuffer = 12 };
constexpr uint32_t kDimBuffer = 5;
}  // namespace spv

class SpirvModule {
 public:
  SpirvModule(std::span<const uint32_t> words, const std::string& shader) : shader_(shader) {
    if (words.size() < 5 || words[0] != spv::kMagic) fail("is not SPIR-V");
    for (size_t i = 5; i < words.size();) {
      uint32_t count = words[i] >> 16, op = words[i] & 0xffffu;
      if (count == 0 || i + count > words.size()) fail("has a truncated instruction");
      instructions_.emplace_back(op, words.subspan(i, count));
      auto operands = words.subspan(i + 1, count - 1);
      if (op >= spv::TypeInt && op <= spv::TypePointer && !operands.empty()) types_[operands[0]] = {op, operands};
      if (op == spv::Constant && operands.size() >= 3) constants_[operands[1]] = operands[2];
      if (op == spv::Decorate && operands.size() >= 2)
        decorations_[{operands[0], operands[1]}] = operands.size() >= 3 ? operands[2] : 1u;
      if (op == spv::MemberDecorate && operands.size() >= 4 && operands[2] == spv::Offset)
        member_offsets_[{operands[0], operands[1]}] = operands[3];
      i += count;
    }
  }

  ShaderInterface shader_interface() const {
    ShaderInterface result;
    std::map<uint32_t, BindingType> bindings;
    for (const auto& [op, words] : instructions_) {
      if (op == spv::Decorate && words.size() >= 4 && words[2] == spv::SpecId)
        result.specialization_ids.push_back(words[3]);
      if (op != spv::Variable || words.size() < 4) continue;
      const uint32_t variable = words[2], storage = words[3];
      if (storage != spv::UniformConstant && storage != spv::Uniform && storage != spv::StorageBuffer &&
          storage != spv::PushConstant)
        continue;
      const uint32_t pointee = operand(type(words[1]), 2);
      if (storage == spv::PushConstant) {
        result.push_constant_bytes = size_of(pointee);
        flatten(pointee, 0, result.push_constant_offsets);
        continue;
      }
      if (decoration(variable, spv::DescriptorSet).value_or(0) != 0) fail("uses a descriptor set other than 0");
      std::optional<uint32_t> binding = decoration(variable, spv::Binding);
      if (!binding) fail("has a resource without a binding index");
      if (!bindings.emplace(*binding, binding_type(storage, pointee, *binding)).second)
        fail("declares binding " + std::to_string(*binding) + " twice");
    }
    for (const auto& [index, kind] : bindings) {
      if (index != result.bindings.size()) fail("leaves binding " + std::to_string(result.bindings.size()) + " unused");
      result.bindings.push_back(kind);
    }
    std::sort(result.specialization_ids.begin(), result.specialization_ids.end());
    return result;
  }

 private:
  struct Type {
    uint32_t op = 0;
    std::span<const uint32_t> operands;  // operands[0] is the result id
  };

  [[noreturn]] void fail(const std::string& what) const {
    throw std::logic_error("shader '" + shader_ + "' " + what);
  }

  uint32_t operand(const Type& t, size_t index) const {
    if (index >= t.operands.size()) fail("has a malformed type instruction");
    return t.operands[index];
  }

  const Type& type(uint32_t id) const {
    auto it = types_.find(id);
    if (it == types_.end()) fail("refers to an unknown type %" + std::to_string(id));
    return it->second;
  }

  std::optional<uint32_t> decoration(uint32_t id, uint32_t which) const {
    auto it = decorations_.find({id, which});
    if (it == decorations_.end()) return std::nullopt;
    return it->second;
  }

  BindingType binding_type(uint32_t storage, uint32_t pointee, uint32_t binding) const {
    const Type& t = type(pointee);
    if (storage == spv::StorageBuffer) return BindingType::Storage;
    // SPIR-V before 1.3 declares storage buffers as Uniform blocks decorated BufferBlock.
    if (storage == spv::Uniform)
      return decoration(pointee, spv::BufferBlock) ? BindingType::Storage : BindingType::Uniform;
    const Type& image = t.op == spv::TypeSampledImage ? type(operand(t, 1)) : t;
    if (image.op == spv::TypeImage && image.operands.size() >= 7 && image.operands[2] == spv::kDimBuffer) {
      if (image.operands[6] == 1) return BindingType::UniformTexel;
      if (image.operands[6] == 2) return BindingType::StorageTexel;
    }
    fail("binds something other than a buffer or texel buffer at binding " + std::to_string(binding));
  }

  uint32_t array_length(const Type& t) const {
    auto it = constants_.find(operand(t, 2));
    if (it == constants_.end()) fail("has a push-constant array whose length is not a constant");
    return it->second;
  }

  uint32_t size_of(uint32_t id) const {
    const Type& t = type(id);
    switch (t.op) {
      case spv::TypeInt:
      case spv::TypeFloat: return operand(t, 1) / 8;
      case spv::TypeVector:
      case spv::TypeMatrix: return size_of(operand(t, 1)) * operand(t, 2);
      case spv::TypeArray: return array_length(t) * decoration(id, spv::ArrayStride).value_or(size_of(operand(t, 1)));
      case spv::TypeStruct: {
        uint32_t end = 0;
        for (uint32_t m = 0; m + 1 < t.operands.size(); ++m)
          end = std::max(end, member_offset(id, m) + size_of(t.operands[m + 1]));
        return end;
      }
      default: fail("has a push-constant member of unsupported type");
    }
  }

  void flatten(uint32_t id, uint32_t base, std::vector<uint32_t>& offsets) const {
    const Type& t = type(id);
    switch (t.op) {
      case spv::TypeInt:
      case spv::TypeFloat: offsets.push_back(base); return;
      case spv::TypeVector:
      case spv::TypeMatrix:
        for (uint32_t i = 0; i < operand(t, 2); ++i) flatten(operand(t, 1), base + i * size_of(operand(t, 1)), offsets);
        return;
      case spv::TypeArray: {
        uint32_t stride = decoration(id, spv::ArrayStride).value_or(size_of(operand(t, 1)));
        for (uint32_t i = 0; i < array_length(t); ++i) flatten(operand(t, 1), base + i * stride, offsets);
        return;
      }
      case spv::TypeStruct:
        for (uint32_t m = 0; m + 1 < t.operands.size(); ++m)
          flatten(t.operands[m + 1], base + member_offset(id, m), offsets);
        return;
      default: fail("has a push-constant member of unsupported type");
    }
  }

  uint32_t member_offset(uint32_t structure, uint32_t member) const {
    auto it = member_offsets_.find({structure, member});
    if (it == member_offsets_.end()) fail("has a push-constant member without an offset");
    return it->second;
  }

  std::string shader_;
  std::vector<std::pair<uint32_t, std::span<const uint32_t>>> instructions_;
  std::map<uint32_t, Type> types_;
  std::map<uint32_t, uint32_t> constants_;
  std::map<std::pair<uint32_t, uint32_t>, uint32_t> decorations_;
  std::map<std::pair<uint32_t, uint32_t>, uint32_t> member_offsets_;
};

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

ShaderInterface reflect_shader(std::span<const uint32_t> spirv, const std::string& shader) {
  return SpirvModule(spirv, shader).shader_interface();
}

Kernel::Kernel(Context& context, const KernelDesc& desc, uint32_t push_constant_bytes) : desc_(desc) {
  const VulkanFunctions& vk = context.vk();
  const VkDevice device = context.device();
  const Capabilities& caps = context.caps();
  if (desc.local_size_x == 0 || desc.local_size_x > caps.max_workgroup_invocations)
    throw UnsupportedError("kernel '" + desc.shader + "' asks for workgroups of " + std::to_string(desc.local_size_x) +
                           "; the device allows " + std::to_string(caps.max_workgroup_invocations));
  std::vector<uint32_t> spirv = embedded_spirv(desc.shader);
  VkShaderModuleCreateInfo module_info{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
  module_info.codeSize = spirv.size() * sizeof(uint32_t);
  module_info.pCode = spirv.data();
  VkShaderModule module = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(vk.vkCreateShaderModule(device, &module_info, nullptr, &module));
  module_ = {device, module, vk.vkDestroyShaderModule};

  // The module is the shader as the device sees it; its interface is checked against what
  // the host passes before any pipeline is built on it.
  shader_interface_ = reflect_shader(spirv, desc.shader);
  if (push_constant_bytes != shader_interface_.push_constant_bytes)
    throw std::logic_error("kernel '" + desc.shader + "' reads " +
                           std::to_string(shader_interface_.push_constant_bytes) +
                           " bytes of push constants; the host struct has " + std::to_string(push_constant_bytes));
  if (push_constant_bytes > caps.max_push_constant_bytes)
    throw UnsupportedError("kernel '" + desc.shader + "' needs " + std::to_string(push_constant_bytes) +
                           " bytes of push constants; the device allows " + std::to_string(caps.max_push_constant_bytes));
  std::vector<uint32_t> constants{desc.local_size_x};
  std::vector<VkSpecializationMapEntry> entries{{SLAIM_SPEC_LOCAL_SIZE_X, 0, sizeof(uint32_t)}};
  for (const SpecializationConstant& s : desc.specialization) {
    if (!std::binary_search(shader_interface_.specialization_ids.begin(), shader_interface_.specialization_ids.end(), s.id))
      throw std::logic_error("kernel '" + desc.shader + "' declares no specialisation constant " + std::to_string(s.id));
    entries.push_back({s.id, static_cast<uint32_t>(constants.size() * sizeof(uint32_t)), sizeof(uint32_t)});
    constants.push_back(s.value);
  }

  std::vector<VkDescriptorSetLayoutBinding> bindings;
  for (uint32_t i = 0; i < shader_interface_.bindings.size(); ++i) {
    VkDescriptorSetLayoutBinding binding{};
    binding.binding = i;
    binding.descriptorType = descriptor_type(shader_interface_.bindings[i]);
    binding.descriptorCount = 1;
    binding.stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
    bindings.push_back(binding);
  }
  VkDescriptorSetLayoutCreateInfo set_info{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  set_info.bindingCount = static_cast<uint32_t>(bindings.size());
  set_info.pBindings = bindings.data();
  VkDescriptorSetLayout set_layout = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(vk.vkCreateDescriptorSetLayout(device, &set_info, nullptr, &set_layout));
  set_layout_ = {device, set_layout, vk.vkDestroyDescriptorSetLayout};

  VkPushConstantRange push{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_constant_bytes};
  VkPipelineLayoutCreateInfo layout_info{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  layout_info.setLayoutCount = 1;
  layout_info.pSetLayouts = set_layout_.address();
  layout_info.pushConstantRangeCount = push_constant_bytes ? 1 : 0;
  layout_info.pPushConstantRanges = &push;
  VkPipelineLayout layout = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(vk.vkCreatePipelineLayout(device, &layout_info, nullptr, &layout));
  layout_ = {device, layout, vk.vkDestroyPipelineLayout};

  VkSpecializationInfo specialization{static_cast<uint32_t>(entries.size()), entries.data(),
                                      constants.size() * sizeof(uint32_t), constants.data()};
  VkComputePipelineCreateInfo pipeline_info{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
  pipeline_info.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO};
  pipeline_info.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  pipeline_info.stage.module = module_.get();
  pipeline_info.stage.pName = "main";
  pipeline_info.stage.pSpecializationInfo = &specialization;
  pipeline_info.layout = layout_.get();
  VkPipeline pipeline = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(vk.vkCreateComputePipelines(device, VK_NULL_HANDLE, 1, &pipeline_info, nullptr, &pipeline));
  pipeline_ = {device, pipeline, vk.vkDestroyPipeline};
}

}  // namespace slaim::gpu
