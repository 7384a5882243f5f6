#pragma once
// The Vulkan entry points slaim uses, loaded at run time from the system loader (or from
// an application's vkGetInstanceProcAddr when a device is adopted).
#include <vulkan/vulkan.h>

#define SLAIM_VK_GLOBAL_FUNCTIONS(X)        \
  X(vkCreateInstance)                       \
  X(vkEnumerateInstanceExtensionProperties) \
  X(vkEnumerateInstanceLayerProperties)     \
  X(vkEnumerateInstanceVersion)

#define SLAIM_VK_INSTANCE_FUNCTIONS(X)        \
  X(vkDestroyInstance)                        \
  X(vkEnumeratePhysicalDevices)               \
  X(vkGetPhysicalDeviceProperties)            \
  X(vkGetPhysicalDeviceProperties2)           \
  X(vkGetPhysicalDeviceFeatures2)             \
  X(vkGetPhysicalDeviceMemoryProperties)      \
  X(vkGetPhysicalDeviceQueueFamilyProperties) \
  X(vkGetPhysicalDeviceFormatProperties)      \
  X(vkEnumerateDeviceExtensionProperties)     \
  X(vkCreateDevice)                           \
  X(vkGetDeviceProcAddr)

#define SLAIM_VK_INSTANCE_EXTENSION_FUNCTIONS(X) \
  X(vkCreateDebugUtilsMessengerEXT)              \
  X(vkDestroyDebugUtilsMessengerEXT)

#define SLAIM_VK_DEVICE_FUNCTIONS(X)   \
  X(vkDestroyDevice)                   \
  X(vkGetDeviceQueue)                  \
  X(vkCreateBuffer)                    \
  X(vkDestroyBuffer)                   \
  X(vkGetBufferMemoryRequirements)     \
  X(vkAllocateMemory)                  \
  X(vkFreeMemory)                      \
  X(vkBindBufferMemory)                \
  X(vkMapMemory)                       \
  X(vkUnmapMemory)                     \
  X(vkCreateBufferView)                \
  X(vkDestroyBufferView)               \
  X(vkCreateShaderModule)              \
  X(vkDestroyShaderModule)             \
  X(vkCreateDescriptorSetLayout)       \
  X(vkDestroyDescriptorSetLayout)      \
  X(vkCreatePipelineLayout)            \
  X(vkDestroyPipelineLayout)           \
  X(vkCreateComputePipelines)          \
  X(vkDestroyPipeline)                 \
  X(vkCreateDescriptorPool)            \
  X(vkDestroyDescriptorPool)           \
  X(vkResetDescriptorPool)             \
  X(vkAllocateDescriptorSets)          \
  X(vkUpdateDescriptorSets)            \
  X(vkCreateCommandPool)               \
  X(vkDestroyCommandPool)              \
  X(vkResetCommandPool)                \
  X(vkAllocateCommandBuffers)          \
  X(vkFreeCommandBuffers)              \
  X(vkBeginCommandBuffer)              \
  X(vkEndCommandBuffer)                \
  X(vkCmdBindPipeline)                 \
  X(vkCmdBindDescriptorSets)           \
  X(vkCmdPushConstants)                \
  X(vkCmdDispatch)                     \
  X(vkCmdDispatchIndirect)             \
  X(vkCmdPipelineBarrier)              \
  X(vkCmdCopyBuffer)                   \
  X(vkCmdFillBuffer)                   \
  X(vkCmdUpdateBuffer)                 \
  X(vkCmdWriteTimestamp)               \
  X(vkCmdResetQueryPool)               \
  X(vkCreateQueryPool)                 \
  X(vkDestroyQueryPool)                \
  X(vkGetQueryPoolResults)             \
  X(vkCreateFence)                     \
  X(vkDestroyFence)                    \
  X(vkResetFences)                     \
  X(vkWaitForFences)                   \
  X(vkQueueSubmit)                     \
  X(vkQueueWaitIdle)                   \
  X(vkDeviceWaitIdle)

namespace slaim::gpu {

#define SLAIM_VK_DECLARE_MEMBER(name) PFN_##name name = nullptr;
struct VulkanFunctions {
  PFN_vkGetInstanceProcAddr vkGetInstanceProcAddr = nullptr;
  SLAIM_VK_GLOBAL_FUNCTIONS(SLAIM_VK_DECLARE_MEMBER)
  SLAIM_VK_INSTANCE_FUNCTIONS(SLAIM_VK_DECLARE_MEMBER)
  SLAIM_VK_INSTANCE_EXTENSION_FUNCTIONS(SLAIM_VK_DECLARE_MEMBER)
  SLAIM_VK_DEVICE_FUNCTIONS(SLAIM_VK_DECLARE_MEMBER)

  // Fills the global entry points from the system loader; throws a readable error when
  // no loader is installed.
  void load_global();
  void load_global(PFN_vkGetInstanceProcAddr get_instance_proc_addr);
  void load_instance(VkInstance instance);
  void load_device(VkDevice device);
};
#undef SLAIM_VK_DECLARE_MEMBER

}  // namespace slaim::gpu
