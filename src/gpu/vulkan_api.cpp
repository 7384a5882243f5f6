#include "slaim/gpu/vulkan_api.hpp"

#include <dlfcn.h>

#include "slaim/gpu/error.hpp"

namespace slaim::gpu {
namespace {

PFN_vkGetInstanceProcAddr open_system_loader() {
  static PFN_vkGetInstanceProcAddr entry = [] {
    void* library = dlopen("libvulkan.so.1", RTLD_NOW | RTLD_LOCAL);
    if (!library) library = dlopen("libvulkan.so", RTLD_NOW | RTLD_LOCAL);
    if (!library) return PFN_vkGetInstanceProcAddr{nullptr};
    return reinterpret_cast<PFN_vkGetInstanceProcAddr>(dlsym(library, "vkGetInstanceProcAddr"));
  }();
  if (!entry) {
    throw UnsupportedError(
        "no Vulkan loader (libvulkan.so.1) found: install it, e.g. `apt-get install libvulkan1 "
        "mesa-vulkan-drivers` for the loader and the CPU device lavapipe");
  }
  return entry;
}

}  // namespace

void VulkanFunctions::load_global() { load_global(open_system_loader()); }

void VulkanFunctions::load_global(PFN_vkGetInstanceProcAddr get_instance_proc_addr) {
  vkGetInstanceProcAddr = get_instance_proc_addr;
#define SLAIM_VK_LOAD(name) name = reinterpret_cast<PFN_##name>(vkGetInstanceProcAddr(VK_NULL_HANDLE, #name));
  SLAIM_VK_GLOBAL_FUNCTIONS(SLAIM_VK_LOAD)
#undef SLAIM_VK_LOAD
  if (!vkCreateInstance) throw UnsupportedError("the Vulkan loader does not provide vkCreateInstance");
}

void VulkanFunctions::load_instance(VkInstance instance) {
#define SLAIM_VK_LOAD(name)                                                          \
  name = reinterpret_cast<PFN_##name>(vkGetInstanceProcAddr(instance, #name));       \
  if (!name) throw UnsupportedError("the Vulkan loader does not provide " #name);
  SLAIM_VK_INSTANCE_FUNCTIONS(SLAIM_VK_LOAD)
#undef SLAIM_VK_LOAD
#define SLAIM_VK_LOAD_OPTIONAL(name) \
  name = reinterpret_cast<PFN_##name>(vkGetInstanceProcAddr(instance, #name));
  SLAIM_VK_INSTANCE_EXTENSION_FUNCTIONS(SLAIM_VK_LOAD_OPTIONAL)
#undef SLAIM_VK_LOAD_OPTIONAL
}

void VulkanFunctions::load_device(VkDevice device) {
#define SLAIM_VK_LOAD(name)                                                  \
  name = reinterpret_cast<PFN_##name>(vkGetDeviceProcAddr(device, #name));   \
  if (!name) throw UnsupportedError("the Vulkan device does not provide " #name);
  SLAIM_VK_DEVICE_FUNCTIONS(SLAIM_VK_LOAD)
#undef SLAIM_VK_LOAD
}

}  // namespace slaim::gpu
