#include "slaim/gpu/context.hpp"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <utility>

#include "slaim/gpu/error.hpp"

namespace slaim::gpu {
namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";

VKAPI_ATTR VkBool32 VKAPI_CALL on_validation_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                     VkDebugUtilsMessageTypeFlagsEXT,
                                                     const VkDebugUtilsMessengerCallbackDataEXT* data,
                                                     void* user) {
  static_cast<Context*>(user)->record_validation_message(severity, data->pMessage ? data->pMessage : "");
  return VK_FALSE;
}

VkDebugUtilsMessengerCreateInfoEXT messenger_info(Context* context) {
  VkDebugUtilsMessengerCreateInfoEXT info{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
  info.messageSeverity =
      VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
  info.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT |
                     VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                     VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
  info.pfnUserCallback = on_validation_message;
  info.pUserData = context;
  return info;
}

bool has_extension(const std::vector<VkExtensionProperties>& extensions, const char* name) {
  return std::any_of(extensions.begin(), extensions.end(),
                     [&](const VkExtensionProperties& e) { return std::strcmp(e.extensionName, name) == 0; });
}

std::vector<VkExtensionProperties> device_extensions(const VulkanFunctions& vk, VkPhysicalDevice device) {
  uint32_t count = 0;
  vk.vkEnumerateDeviceExtensionProperties(device, nullptr, &count, nullptr);
  std::vector<VkExtensionProperties> extensions(count);
  vk.vkEnumerateDeviceExtensionProperties(device, nullptr, &count, extensions.data());
  return extensions;
}

std::vector<VkQueueFamilyProperties> queue_families(const VulkanFunctions& vk, VkPhysicalDevice device) {
  uint32_t count = 0;
  vk.vkGetPhysicalDeviceQueueFamilyProperties(device, &count, nullptr);
  std::vector<VkQueueFamilyProperties> families(count);
  vk.vkGetPhysicalDeviceQueueFamilyProperties(device, &count, families.data());
  return families;
}

int compute_queue_family(const VulkanFunctions& vk, VkPhysicalDevice device) {
  auto families = queue_families(vk, device);
  for (size_t i = 0; i < families.size(); ++i)
    if (families[i].queueFlags & VK_QUEUE_COMPUTE_BIT) return static_cast<int>(i);
  return -1;
}

struct AtomicFloatSupport {
  bool extension = false;
  bool buffer_add = false;
  bool shared_add = false;
};

AtomicFloatSupport atomic_float_support(const VulkanFunctions& vk, VkPhysicalDevice device) {
  AtomicFloatSupport support;
  support.extension = has_extension(device_extensions(vk, device), VK_EXT_SHADER_ATOMIC_FLOAT_EXTENSION_NAME);
  if (!support.extension) return support;
  VkPhysicalDeviceShaderAtomicFloatFeaturesEXT atomic{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SHADER_ATOMIC_FLOAT_FEATURES_EXT};
  VkPhysicalDeviceFeatures2 features{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
  features.pNext = &atomic;
  vk.vkGetPhysicalDeviceFeatures2(device, &features);
  support.buffer_add = atomic.shaderBufferFloat32AtomicAdd;
  support.shared_add = atomic.shaderSharedFloat32AtomicAdd;
  return support;
}

Capabilities summarize(const VulkanFunctions& vk, VkPhysicalDevice device, bool atomic_buffer, bool atomic_shared) {
  Capabilities caps;
  VkPhysicalDeviceProperties base{};
  vk.vkGetPhysicalDeviceProperties(device, &base);
  VkPhysicalDeviceSubgroupProperties subgroup{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
  VkPhysicalDeviceDriverProperties driver{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES};
  VkPhysicalDeviceProperties2 properties{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  properties.pNext = &subgroup;
  bool has_driver_properties = base.apiVersion >= VK_API_VERSION_1_2 ||
                               has_extension(device_extensions(vk, device), VK_KHR_DRIVER_PROPERTIES_EXTENSION_NAME);
  if (has_driver_properties) subgroup.pNext = &driver;
  vk.vkGetPhysicalDeviceProperties2(device, &properties);
  const VkPhysicalDeviceLimits& limits = base.limits;

  caps.device_name = base.deviceName;
  if (has_driver_properties) {
    caps.driver_name = driver.driverName;
    caps.driver_info = driver.driverInfo;
  }
  caps.api_version = base.apiVersion;
  caps.vendor_id = base.vendorID;
  caps.device_id = base.deviceID;
  caps.device_type = base.deviceType;
  caps.subgroup_size = subgroup.subgroupSize;
  caps.max_storage_buffer_range = limits.maxStorageBufferRange;
  caps.max_uniform_buffer_range = limits.maxUniformBufferRange;
  caps.max_texel_buffer_elements = limits.maxTexelBufferElements;
  caps.max_shared_memory_bytes = limits.maxComputeSharedMemorySize;
  caps.max_push_constant_bytes = limits.maxPushConstantsSize;
  for (int i = 0; i < 3; ++i) caps.max_workgroup_count[i] = limits.maxComputeWorkGroupCount[i];
  caps.max_workgroup_invocations = limits.maxComputeWorkGroupInvocations;
  caps.min_storage_buffer_offset_alignment = limits.minStorageBufferOffsetAlignment;
  caps.min_uniform_buffer_offset_alignment = limits.minUniformBufferOffsetAlignment;
  caps.min_texel_buffer_offset_alignment = limits.minTexelBufferOffsetAlignment;
  caps.float_atomic_add_buffer = atomic_buffer;
  caps.float_atomic_add_shared = atomic_shared;
  int family = compute_queue_family(vk, device);
  caps.timestamps = family >= 0 && limits.timestampComputeAndGraphics &&
                    queue_families(vk, device)[family].timestampValidBits > 0;
  caps.timestamp_period_ns = limits.timestampPeriod;
  VkPhysicalDeviceMemoryProperties memory{};
  vk.vkGetPhysicalDeviceMemoryProperties(device, &memory);
  for (uint32_t i = 0; i < memory.memoryHeapCount; ++i)
    if (memory.memoryHeaps[i].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT) caps.device_local_bytes += memory.memoryHeaps[i].size;
  return caps;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

constexpr const char* kNoDriverMessage =
    "no Vulkan 1.1 driver found: install one, e.g. `apt-get install mesa-vulkan-drivers` for lavapipe";

struct InstanceOnly {
  VulkanFunctions vk;
  OwnedRoot<VkInstance> instance;
  InstanceOnly() {
    vk.load_global();
    VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
    app.pApplicationName = "slaim";
    app.apiVersion = VK_API_VERSION_1_1;
    VkInstanceCreateInfo info{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
    info.pApplicationInfo = &app;
    VkInstance created = VK_NULL_HANDLE;
    const VkResult result = vk.vkCreateInstance(&info, nullptr, &created);
    if (result == VK_ERROR_INCOMPATIBLE_DRIVER) throw UnsupportedError(kNoDriverMessage);
    SLAIM_VK_CHECK(result);
    // Owned before the entry points load, which can throw.
    instance = {created, reinterpret_cast<PFN_vkDestroyInstance>(vk.vkGetInstanceProcAddr(created, "vkDestroyInstance"))};
    vk.load_instance(created);
  }
};

std::vector<PhysicalDeviceSummary> summarize_all(const VulkanFunctions& vk, VkInstance instance) {
  uint32_t count = 0;
  SLAIM_VK_CHECK(vk.vkEnumeratePhysicalDevices(instance, &count, nullptr));
  std::vector<VkPhysicalDevice> devices(count);
  SLAIM_VK_CHECK(vk.vkEnumeratePhysicalDevices(instance, &count, devices.data()));
  std::vector<PhysicalDeviceSummary> out;
  for (uint32_t i = 0; i < count; ++i) {
    AtomicFloatSupport atomic = atomic_float_support(vk, devices[i]);
    PhysicalDeviceSummary summary;
    summary.index = i;
    summary.caps = summarize(vk, devices[i], atomic.buffer_add, atomic.shared_add);
    summary.has_compute_queue = compute_queue_family(vk, devices[i]) >= 0;
    out.push_back(std::move(summary));
  }
  return out;
}

}  // namespace

std::string Capabilities::device_type_name() const {
  switch (device_type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete GPU";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated GPU";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual GPU";
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return "CPU";
    default: return "other";
  }
}

std::string Capabilities::api_version_string() const {
  return std::to_string(VK_API_VERSION_MAJOR(api_version)) + "." + std::to_string(VK_API_VERSION_MINOR(api_version)) +
         "." + std::to_string(VK_API_VERSION_PATCH(api_version));
}

std::vector<PhysicalDeviceSummary> list_devices() {
  InstanceOnly instance;
  return summarize_all(instance.vk, instance.instance.get());
}

uint32_t select_device(const std::vector<PhysicalDeviceSummary>& devices, const std::string& requested) {
  std::string selector = requested;
  if (selector.empty()) {
    const char* env = std::getenv("SLAIM_DEVICE");
    if (env) selector = env;
  }
  std::vector<const PhysicalDeviceSummary*> usable;
  for (const auto& d : devices)
    if (d.has_compute_queue) usable.push_back(&d);
  if (usable.empty()) {
    throw UnsupportedError(
        "no Vulkan device with a compute queue found: install a driver, e.g. `apt-get install "
        "mesa-vulkan-drivers` for the CPU device lavapipe, or your GPU vendor's Vulkan driver");
  }
  if (selector.empty()) {
    auto rank = [](VkPhysicalDeviceType t) {
      switch (t) {
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 0;
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 1;
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
        case VK_PHYSICAL_DEVICE_TYPE_CPU: return 3;
        default: return 4;
      }
    };
    auto best = std::min_element(usable.begin(), usable.end(), [&](auto* a, auto* b) {
      return rank(a->caps.device_type) < rank(b->caps.device_type);
    });
    return (*best)->index;
  }
  bool numeric = std::all_of(selector.begin(), selector.end(), [](unsigned char c) { return std::isdigit(c); });
  for (const auto* d : usable) {
    if (numeric ? std::to_string(d->index) == selector
                : lower(d->caps.device_name).find(lower(selector)) != std::string::npos)
      return d->index;
  }
  std::ostringstream list;
  for (const auto& d : devices) list << (d.index ? ", " : "") << d.index << ": " << d.caps.device_name;
  throw UnsupportedError("no Vulkan device matches '" + selector + "' (from --device or SLAIM_DEVICE); devices: " +
                         list.str());
}

Context::Context(const ContextOptions& options) {
  force_cas_atomics_ = options.force_cas_atomics;
  on_validation_message_ = options.on_validation_message;
  vk_.load_global();
  create_instance(options);
  create_device(options);
}

Context::Context(const AdoptedDevice& adopted, const ContextOptions& options) {
  force_cas_atomics_ = options.force_cas_atomics;
  on_validation_message_ = options.on_validation_message;
  if (!adopted.instance || !adopted.physical_device || !adopted.device || !adopted.queue)
    throw UnsupportedError("adopting a Vulkan device needs the instance, physical device, device and queue");
  if (adopted.get_instance_proc_addr) vk_.load_global(adopted.get_instance_proc_addr);
  else vk_.load_global();
  instance_ = OwnedRoot<VkInstance>::adopted(adopted.instance);
  physical_device_ = adopted.physical_device;
  device_ = OwnedRoot<VkDevice>::adopted(adopted.device);
  queue_ = adopted.queue;
  queue_family_ = adopted.queue_family;
  queue_lock_ = adopted.queue_lock;
  vk_.load_instance(instance());
  vk_.load_device(device());
  auto families = queue_families(vk_, physical_device_);
  if (queue_family_ >= families.size() || !(families[queue_family_].queueFlags & VK_QUEUE_COMPUTE_BIT))
    throw UnsupportedError("the adopted queue family " + std::to_string(queue_family_) + " has no compute support");
  AtomicFloatSupport atomic = atomic_float_support(vk_, physical_device_);
  query_capabilities(adopted.float_atomic_add_enabled && atomic.buffer_add);
  caps_.float_atomic_add_shared = adopted.float_atomic_add_enabled && atomic.shared_add;
  create_one_time_objects();
}

void Context::create_instance(const ContextOptions& options) {
  std::vector<const char*> layers;
  std::vector<const char*> extensions;
  uint32_t count = 0;
  vk_.vkEnumerateInstanceExtensionProperties(nullptr, &count, nullptr);
  std::vector<VkExtensionProperties> available(count);
  vk_.vkEnumerateInstanceExtensionProperties(nullptr, &count, available.data());

  VkDebugUtilsMessengerCreateInfoEXT messenger = messenger_info(this);
  if (options.validation) {
    vk_.vkEnumerateInstanceLayerProperties(&count, nullptr);
    std::vector<VkLayerProperties> layer_list(count);
    vk_.vkEnumerateInstanceLayerProperties(&count, layer_list.data());
    bool found = std::any_of(layer_list.begin(), layer_list.end(),
                             [](const VkLayerProperties& l) { return std::strcmp(l.layerName, kValidationLayer) == 0; });
    if (!found)
      throw UnsupportedError(std::string("validation was requested but ") + kValidationLayer +
                             " is not installed: `apt-get install vulkan-validationlayers`");
    if (!has_extension(available, VK_EXT_DEBUG_UTILS_EXTENSION_NAME))
      throw UnsupportedError("validation was requested but the loader lacks VK_EXT_debug_utils");
    layers.push_back(kValidationLayer);
    extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    vk_.vkEnumerateInstanceExtensionProperties(kValidationLayer, &count, nullptr);
    std::vector<VkExtensionProperties> layer_extensions(count);
    vk_.vkEnumerateInstanceExtensionProperties(kValidationLayer, &count, layer_extensions.data());
    if (!has_extension(layer_extensions, VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME))
      throw UnsupportedError(std::string("validation was requested but ") + kValidationLayer +
                             " lacks VK_EXT_validation_features, needed for synchronization validation");
    extensions.push_back(VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME);
    validation_enabled_ = true;
  }
  VkInstanceCreateInfo info{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  // Portability drivers (MoltenVK) are listed only when the application opts in.
  if (has_extension(available, VK_KHR_PORTABILITY_ENUMERATION_EXTENSION_NAME)) {
    extensions.push_back(VK_KHR_PORTABILITY_ENUMERATION_EXTENSION_NAME);
    info.flags |= VK_INSTANCE_CREATE_ENUMERATE_PORTABILITY_BIT_KHR;
  }
  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "slaim";
  app.pEngineName = "slaim";
  app.apiVersion = VK_API_VERSION_1_1;
  info.pApplicationInfo = &app;
  info.enabledLayerCount = static_cast<uint32_t>(layers.size());
  info.ppEnabledLayerNames = layers.data();
  info.enabledExtensionCount = static_cast<uint32_t>(extensions.size());
  info.ppEnabledExtensionNames = extensions.data();
  const VkValidationFeatureEnableEXT enabled_features[] = {VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT};
  VkValidationFeaturesEXT features{VK_STRUCTURE_TYPE_VALIDATION_FEATURES_EXT};
  features.enabledValidationFeatureCount = 1;
  features.pEnabledValidationFeatures = enabled_features;
  features.pNext = &messenger;
  if (validation_enabled_) info.pNext = &features;
  VkInstance instance = VK_NULL_HANDLE;
  VkResult result = vk_.vkCreateInstance(&info, nullptr, &instance);
  if (result == VK_ERROR_INCOMPATIBLE_DRIVER)
    throw UnsupportedError(kNoDriverMessage);
  SLAIM_VK_CHECK(result);
  // Owned before the entry points are loaded, which throws when one is missing.
  instance_ = {instance,
               reinterpret_cast<PFN_vkDestroyInstance>(vk_.vkGetInstanceProcAddr(instance, "vkDestroyInstance"))};
  vk_.load_instance(instance);
  if (validation_enabled_) {
    VkDebugUtilsMessengerEXT handle = VK_NULL_HANDLE;
    SLAIM_VK_CHECK(vk_.vkCreateDebugUtilsMessengerEXT(instance, &messenger, nullptr, &handle));
    messenger_ = {instance, handle, vk_.vkDestroyDebugUtilsMessengerEXT};
  }
}

void Context::create_device(const ContextOptions& options) {
  auto devices = summarize_all(vk_, instance());
  uint32_t index = select_device(devices, options.device);
  uint32_t count = 0;
  vk_.vkEnumeratePhysicalDevices(instance(), &count, nullptr);
  std::vector<VkPhysicalDevice> handles(count);
  vk_.vkEnumeratePhysicalDevices(instance(), &count, handles.data());
  physical_device_ = handles[index];
  if (devices[index].caps.api_version < VK_API_VERSION_1_1)
    throw UnsupportedError("device '" + devices[index].caps.device_name + "' supports only Vulkan " +
                           devices[index].caps.api_version_string() + "; slaim needs Vulkan 1.1");
  queue_family_ = static_cast<uint32_t>(compute_queue_family(vk_, physical_device_));

  float priority = 1.0f;
  VkDeviceQueueCreateInfo queue_info{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
  queue_info.queueFamilyIndex = queue_family_;
  queue_info.queueCount = 1;
  queue_info.pQueuePriorities = &priority;

  AtomicFloatSupport atomic = atomic_float_support(vk_, physical_device_);
  std::vector<const char*> extensions;
  VkPhysicalDeviceShaderAtomicFloatFeaturesEXT atomic_features{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SHADER_ATOMIC_FLOAT_FEATURES_EXT};
  VkPhysicalDeviceFeatures2 features{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
  if (atomic.buffer_add) {
    extensions.push_back(VK_EXT_SHADER_ATOMIC_FLOAT_EXTENSION_NAME);
    atomic_features.shaderBufferFloat32AtomicAdd = VK_TRUE;
    atomic_features.shaderSharedFloat32AtomicAdd = atomic.shared_add;
    features.pNext = &atomic_features;
  }
  VkDeviceCreateInfo info{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
  info.pNext = &features;
  info.queueCreateInfoCount = 1;
  info.pQueueCreateInfos = &queue_info;
  info.enabledExtensionCount = static_cast<uint32_t>(extensions.size());
  info.ppEnabledExtensionNames = extensions.data();
  VkDevice device = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(vk_.vkCreateDevice(physical_device_, &info, nullptr, &device));
  device_ = {device, reinterpret_cast<PFN_vkDestroyDevice>(vk_.vkGetDeviceProcAddr(device, "vkDestroyDevice"))};
  vk_.load_device(device);
  vk_.vkGetDeviceQueue(device, queue_family_, 0, &queue_);
  query_capabilities(atomic.buffer_add);
  caps_.float_atomic_add_shared = atomic.buffer_add && atomic.shared_add;
  create_one_time_objects();
}

void Context::create_one_time_objects() {
  VkCommandPoolCreateInfo pool_info{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  pool_info.queueFamilyIndex = queue_family_;
  pool_info.flags = VK_COMMAND_POOL_CREATE_TRANSIENT_BIT;
  VkCommandPool pool = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(vk_.vkCreateCommandPool(device(), &pool_info, nullptr, &pool));
  one_time_pool_ = {device(), pool, vk_.vkDestroyCommandPool};
  VkFenceCreateInfo fence_info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  VkFence fence = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(vk_.vkCreateFence(device(), &fence_info, nullptr, &fence));
  one_time_fence_ = {device(), fence, vk_.vkDestroyFence};
}

void Context::query_capabilities(bool float_atomics_enabled) {
  caps_ = summarize(vk_, physical_device_, float_atomics_enabled, false);
  vk_.vkGetPhysicalDeviceMemoryProperties(physical_device_, &memory_properties_);
}

Context::~Context() {
  // The application's device runs the application's work too, which may wait on things that
  // happen only after this returns.
  if (device_ && device_.owned()) vk_.vkDeviceWaitIdle(device());
}

Context::QueueGuard::QueueGuard(const std::function<void(bool)>& lock) : lock_(lock) {
  if (lock_) lock_(true);
}

Context::QueueGuard::~QueueGuard() {
  if (lock_) lock_(false);
}

std::string Context::atomic_variant(const std::string& shader) const {
  return shader + (native_float_atomics() ? "_native" : "_cas");
}

const Kernel& Context::cached_kernel(const KernelDesc& desc, uint32_t push_constant_bytes) {
  std::string key = desc.cache_key() + "|" + std::to_string(push_constant_bytes);
  auto it = kernels_.find(key);
  if (it == kernels_.end())
    it = kernels_.emplace(key, std::make_unique<Kernel>(*this, desc, push_constant_bytes)).first;
  return *it->second;
}

void Context::record_validation_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity, const char* text) {
  std::lock_guard lock(messages_mutex_);
  messages_.push_back({severity, text});
  if (on_validation_message_) on_validation_message_(messages_.back());
}

std::vector<ValidationMessage> Context::take_validation_messages() {
  std::lock_guard lock(messages_mutex_);
  return std::exchange(messages_, {});
}

void Context::run_now(const std::function<void(VkCommandBuffer)>& record) {
  VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  alloc.commandPool = one_time_pool_.get();
  alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  alloc.commandBufferCount = 1;
  VkCommandBuffer commands = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(vk_.vkAllocateCommandBuffers(device(), &alloc, &commands));
  VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  SLAIM_VK_CHECK(vk_.vkBeginCommandBuffer(commands, &begin));
  record(commands);
  SLAIM_VK_CHECK(vk_.vkEndCommandBuffer(commands));
  VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &commands;
  SLAIM_VK_CHECK(vk_.vkResetFences(device(), 1, one_time_fence_.address()));
  {
    QueueGuard guard = lock_queue();
    SLAIM_VK_CHECK(vk_.vkQueueSubmit(queue_, 1, &submit, one_time_fence_.get()));
  }
  SLAIM_VK_CHECK(vk_.vkWaitForFences(device(), 1, one_time_fence_.address(), VK_TRUE, UINT64_MAX));
  vk_.vkFreeCommandBuffers(device(), one_time_pool_.get(), 1, &commands);
  ++immediate_submissions_;
}

uint32_t Context::find_memory_type(uint32_t type_bits, VkMemoryPropertyFlags required,
                                   VkMemoryPropertyFlags preferred) const {
  int fallback = -1;
  for (uint32_t i = 0; i < memory_properties_.memoryTypeCount; ++i) {
    if (!(type_bits & (1u << i))) continue;
    VkMemoryPropertyFlags flags = memory_properties_.memoryTypes[i].propertyFlags;
    if ((flags & required) != required) continue;
    if ((flags & preferred) == preferred) return i;
    if (fallback < 0) fallback = static_cast<int>(i);
  }
  if (fallback < 0) throw UnsupportedError("the device has no memory type with the properties slaim needs");
  return static_cast<uint32_t>(fallback);
}

VkMemoryPropertyFlags Context::memory_type_flags(uint32_t type) const {
  return memory_properties_.memoryTypes[type].propertyFlags;
}

void Context::note_allocation(int64_t bytes) {
  allocated_bytes_ = static_cast<uint64_t>(static_cast<int64_t>(allocated_bytes_) + bytes);
  peak_allocated_bytes_ = std::max(peak_allocated_bytes_, allocated_bytes_);
}

}  // namespace slaim::gpu
