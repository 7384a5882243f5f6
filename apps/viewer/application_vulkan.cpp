#include "application_vulkan.hpp"

#define GLFW_INCLUDE_VULKAN
#include <GLFW/glfw3.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace slaim::viewer {
namespace {

const char* const kValidationLayer = "VK_LAYER_KHRONOS_validation";

void check(VkResult result, const char* what) {
  if (result != VK_SUCCESS) throw std::runtime_error(std::string(what) + " failed: VkResult " + std::to_string(result));
}

VKAPI_ATTR VkBool32 VKAPI_CALL on_message(VkDebugUtilsMessageSeverityFlagBitsEXT, VkDebugUtilsMessageTypeFlagsEXT,
                                          const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
  ++static_cast<ValidationLog*>(user)->messages;
  std::fprintf(stderr, "slaim_viewer: validation: %s\n", data->pMessage ? data->pMessage : "");
  return VK_FALSE;
}

void on_glfw_error(int code, const char* description) {
  std::fprintf(stderr, "slaim_viewer: GLFW error %d: %s\n", code, description ? description : "");
}

bool has_extension(const std::vector<VkExtensionProperties>& available, const char* name) {
  return std::any_of(available.begin(), available.end(),
                     [&](const VkExtensionProperties& e) { return std::strcmp(e.extensionName, name) == 0; });
}

std::vector<VkExtensionProperties> instance_extensions(const char* layer) {
  uint32_t count = 0;
  vkEnumerateInstanceExtensionProperties(layer, &count, nullptr);
  std::vector<VkExtensionProperties> extensions(count);
  vkEnumerateInstanceExtensionProperties(layer, &count, extensions.data());
  return extensions;
}

// Discrete GPUs first, then integrated, virtual and CPU devices, as slaim's own context picks.
int device_rank(VkPhysicalDeviceType type) {
  switch (type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 0;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 1;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return 3;
    default: return 4;
  }
}

VkImageMemoryBarrier image_barrier(VkImage image, VkImageLayout from, VkImageLayout to, VkAccessFlags source,
                                   VkAccessFlags destination) {
  VkImageMemoryBarrier barrier{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
  barrier.srcAccessMask = source;
  barrier.dstAccessMask = destination;
  barrier.oldLayout = from;
  barrier.newLayout = to;
  barrier.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  barrier.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  barrier.image = image;
  barrier.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  return barrier;
}

}  // namespace

ApplicationVulkan::ApplicationVulkan(bool validate, ValidationLog& log, const std::optional<WindowOptions>& window)
    : log_(log) {
  try {
    if (window) {
      glfwSetErrorCallback(on_glfw_error);
      if (!glfwInit()) throw std::runtime_error("GLFW could not open the display (use --headless without one)");
      glfw_initialised_ = true;
      if (!glfwVulkanSupported()) throw std::runtime_error("GLFW finds no Vulkan loader with surface support");
    }
    create_instance(validate, window);
    if (window) {
      glfwWindowHint(GLFW_CLIENT_API, GLFW_NO_API);
      glfwWindowHint(GLFW_RESIZABLE, GLFW_FALSE);
      window_ = glfwCreateWindow(window->width, window->height, window->title.c_str(), nullptr, nullptr);
      if (!window_) throw std::runtime_error("GLFW could not create a window");
      check(glfwCreateWindowSurface(instance_, window_, nullptr, &surface_), "glfwCreateWindowSurface");
    }
    pick_device();
    create_device();
    create_frame_objects();
    if (window_) create_swapchain();
  } catch (...) {
    release();
    throw;
  }
}

ApplicationVulkan::~ApplicationVulkan() { release(); }

void ApplicationVulkan::release() {
  if (device_) {
    vkDeviceWaitIdle(device_);
    destroy_swapchain();
    for (OwnedBuffer* buffer : {&picture_staging_, &camera_staging_, &camera_colour_, &camera_depth_}) destroy(*buffer);
    if (camera_uploaded_) vkDestroySemaphore(device_, camera_uploaded_, nullptr);
    if (image_acquired_) vkDestroySemaphore(device_, image_acquired_, nullptr);
    if (view_done_) vkDestroySemaphore(device_, view_done_, nullptr);
    if (fence_) vkDestroyFence(device_, fence_, nullptr);
    if (pool_) vkDestroyCommandPool(device_, pool_, nullptr);
    vkDestroyDevice(device_, nullptr);
    device_ = VK_NULL_HANDLE;
  }
  if (surface_) vkDestroySurfaceKHR(instance_, surface_, nullptr);
  surface_ = VK_NULL_HANDLE;
  if (window_) glfwDestroyWindow(window_);
  window_ = nullptr;
  if (messenger_) {
    auto destroy = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
    destroy(instance_, messenger_, nullptr);
    messenger_ = VK_NULL_HANDLE;
  }
  if (instance_) vkDestroyInstance(instance_, nullptr);
  instance_ = VK_NULL_HANDLE;
  if (glfw_initialised_) glfwTerminate();
  glfw_initialised_ = false;
}

void ApplicationVulkan::create_instance(bool validate, const std::optional<WindowOptions>& window) {
  std::vector<const char*> extensions;
  if (window) {
    uint32_t count = 0;
    const char** required = glfwGetRequiredInstanceExtensions(&count);
    if (!required) throw std::runtime_error("GLFW names no Vulkan surface extensions for this display");
    extensions.assign(required, required + count);
  }
  VkDebugUtilsMessengerCreateInfoEXT messenger_info{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
  messenger_info.messageSeverity =
      VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
  messenger_info.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                               VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
  messenger_info.pfnUserCallback = on_message;
  messenger_info.pUserData = &log_;
  // Synchronization validation too: it reports a missing barrier or semaphore between slaim's
  // work and the application's, which a device that runs commands in order would hide.
  const VkValidationFeatureEnableEXT synchronization = VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT;
  VkValidationFeaturesEXT features{VK_STRUCTURE_TYPE_VALIDATION_FEATURES_EXT};
  features.enabledValidationFeatureCount = 1;
  features.pEnabledValidationFeatures = &synchronization;
  features.pNext = &messenger_info;
  if (validate) {
    uint32_t count = 0;
    vkEnumerateInstanceLayerProperties(&count, nullptr);
    std::vector<VkLayerProperties> layers(count);
    vkEnumerateInstanceLayerProperties(&count, layers.data());
    if (std::none_of(layers.begin(), layers.end(),
                     [](const VkLayerProperties& l) { return std::strcmp(l.layerName, kValidationLayer) == 0; }))
      throw std::runtime_error("--validate: the Khronos validation layer is not installed (Debian: vulkan-validationlayers)");
    extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    if (!has_extension(instance_extensions(kValidationLayer), VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME))
      throw std::runtime_error("--validate: the validation layer lacks " VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME);
    extensions.push_back(VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME);
  }
  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "slaim_viewer";
  app.apiVersion = VK_API_VERSION_1_1;
  VkInstanceCreateInfo info{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  info.pNext = validate ? &features : nullptr;
  info.pApplicationInfo = &app;
  info.enabledLayerCount = validate ? 1 : 0;
  info.ppEnabledLayerNames = &kValidationLayer;
  info.enabledExtensionCount = static_cast<uint32_t>(extensions.size());
  info.ppEnabledExtensionNames = extensions.data();
  check(vkCreateInstance(&info, nullptr, &instance_), "vkCreateInstance");
  if (validate) {
    auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkCreateDebugUtilsMessengerEXT"));
    check(create(instance_, &messenger_info, nullptr, &messenger_), "vkCreateDebugUtilsMessengerEXT");
  }
}

void ApplicationVulkan::pick_device() {
  uint32_t count = 0;
  check(vkEnumeratePhysicalDevices(instance_, &count, nullptr), "vkEnumeratePhysicalDevices");
  std::vector<VkPhysicalDevice> devices(count);
  check(vkEnumeratePhysicalDevices(instance_, &count, devices.data()), "vkEnumeratePhysicalDevices");
  int best_rank = 5;
  for (VkPhysicalDevice device : devices) {
    VkPhysicalDeviceProperties properties;
    vkGetPhysicalDeviceProperties(device, &properties);
    if (device_rank(properties.deviceType) >= best_rank) continue;
    uint32_t families = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(device, &families, nullptr);
    std::vector<VkQueueFamilyProperties> family(families);
    vkGetPhysicalDeviceQueueFamilyProperties(device, &families, family.data());
    for (uint32_t f = 0; f < families; ++f) {
      // One queue runs slaim's compute, the copy into the swapchain image and the presentation.
      if (!(family[f].queueFlags & VK_QUEUE_COMPUTE_BIT)) continue;
      VkBool32 presents = VK_TRUE;
      if (surface_) check(vkGetPhysicalDeviceSurfaceSupportKHR(device, f, surface_, &presents), "surface support");
      if (!presents) continue;
      if (surface_) {
        uint32_t extension_count = 0;
        vkEnumerateDeviceExtensionProperties(device, nullptr, &extension_count, nullptr);
        std::vector<VkExtensionProperties> extensions(extension_count);
        vkEnumerateDeviceExtensionProperties(device, nullptr, &extension_count, extensions.data());
        if (!has_extension(extensions, VK_KHR_SWAPCHAIN_EXTENSION_NAME)) break;
      }
      physical_device_ = device;
      queue_family_ = f;
      device_name_ = properties.deviceName;
      best_rank = device_rank(properties.deviceType);
      break;
    }
  }
  if (!physical_device_)
    throw std::runtime_error(surface_ ? "no Vulkan device has a queue that computes and presents to the window"
                                      : "no Vulkan device has a compute queue");
}

void ApplicationVulkan::create_device() {
  uint32_t count = 0;
  vkEnumerateDeviceExtensionProperties(physical_device_, nullptr, &count, nullptr);
  std::vector<VkExtensionProperties> available(count);
  vkEnumerateDeviceExtensionProperties(physical_device_, nullptr, &count, available.data());
  std::vector<const char*> extensions;
  if (surface_) extensions.push_back(VK_KHR_SWAPCHAIN_EXTENSION_NAME);
  // Native float atomics where the device has them; slaim uses its compare-and-swap path otherwise.
  VkPhysicalDeviceShaderAtomicFloatFeaturesEXT atomics{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SHADER_ATOMIC_FLOAT_FEATURES_EXT};
  VkPhysicalDeviceFeatures2 features{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
  if (has_extension(available, VK_EXT_SHADER_ATOMIC_FLOAT_EXTENSION_NAME)) {
    features.pNext = &atomics;
    vkGetPhysicalDeviceFeatures2(physical_device_, &features);
    float_atomics_ = atomics.shaderBufferFloat32AtomicAdd;
    shared_float_atomics_ = float_atomics_ && atomics.shaderSharedFloat32AtomicAdd;
  }
  features = VkPhysicalDeviceFeatures2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
  atomics = VkPhysicalDeviceShaderAtomicFloatFeaturesEXT{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SHADER_ATOMIC_FLOAT_FEATURES_EXT};
  if (float_atomics_) {
    extensions.push_back(VK_EXT_SHADER_ATOMIC_FLOAT_EXTENSION_NAME);
    atomics.shaderBufferFloat32AtomicAdd = VK_TRUE;
    atomics.shaderSharedFloat32AtomicAdd = shared_float_atomics_;
    features.pNext = &atomics;
  }
  const float priority = 1.0f;
  VkDeviceQueueCreateInfo queue_info{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
  queue_info.queueFamilyIndex = queue_family_;
  queue_info.queueCount = 1;
  queue_info.pQueuePriorities = &priority;
  VkDeviceCreateInfo info{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
  info.pNext = &features;
  info.queueCreateInfoCount = 1;
  info.pQueueCreateInfos = &queue_info;
  info.enabledExtensionCount = static_cast<uint32_t>(extensions.size());
  info.ppEnabledExtensionNames = extensions.data();
  check(vkCreateDevice(physical_device_, &info, nullptr, &device_), "vkCreateDevice");
  vkGetDeviceQueue(device_, queue_family_, 0, &queue_);
}

void ApplicationVulkan::create_frame_objects() {
  VkCommandPoolCreateInfo pool_info{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  pool_info.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
  pool_info.queueFamilyIndex = queue_family_;
  check(vkCreateCommandPool(device_, &pool_info, nullptr, &pool_), "vkCreateCommandPool");
  VkCommandBufferAllocateInfo allocate{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  allocate.commandPool = pool_;
  allocate.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  allocate.commandBufferCount = 3;
  VkCommandBuffer buffers[3];
  check(vkAllocateCommandBuffers(device_, &allocate, buffers), "vkAllocateCommandBuffers");
  slaim_commands_ = buffers[0];
  present_commands_ = buffers[1];
  camera_commands_ = buffers[2];
  VkFenceCreateInfo fence_info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  check(vkCreateFence(device_, &fence_info, nullptr, &fence_), "vkCreateFence");
  VkSemaphoreCreateInfo semaphore_info{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
  check(vkCreateSemaphore(device_, &semaphore_info, nullptr, &view_done_), "vkCreateSemaphore");
  check(vkCreateSemaphore(device_, &semaphore_info, nullptr, &image_acquired_), "vkCreateSemaphore");
  check(vkCreateSemaphore(device_, &semaphore_info, nullptr, &camera_uploaded_), "vkCreateSemaphore");
}

ApplicationVulkan::OwnedBuffer ApplicationVulkan::make_buffer(VkDeviceSize bytes, VkBufferUsageFlags usage,
                                                              VkMemoryPropertyFlags properties, const char* what) {
  OwnedBuffer made;
  VkBufferCreateInfo buffer_info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  buffer_info.size = bytes;
  buffer_info.usage = usage;
  check(vkCreateBuffer(device_, &buffer_info, nullptr, &made.buffer), "vkCreateBuffer");
  VkMemoryRequirements requirements;
  vkGetBufferMemoryRequirements(device_, made.buffer, &requirements);
  VkPhysicalDeviceMemoryProperties memory;
  vkGetPhysicalDeviceMemoryProperties(physical_device_, &memory);
  uint32_t type = 0;
  while (type < memory.memoryTypeCount && (!(requirements.memoryTypeBits & (1u << type)) ||
                                           (memory.memoryTypes[type].propertyFlags & properties) != properties))
    ++type;
  if (type == memory.memoryTypeCount) {
    vkDestroyBuffer(device_, made.buffer, nullptr);
    throw std::runtime_error(std::string("no suitable memory for the ") + what);
  }
  VkMemoryAllocateInfo allocate{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  allocate.allocationSize = requirements.size;
  allocate.memoryTypeIndex = type;
  if (VkResult result = vkAllocateMemory(device_, &allocate, nullptr, &made.memory); result != VK_SUCCESS) {
    vkDestroyBuffer(device_, made.buffer, nullptr);
    check(result, "vkAllocateMemory");
  }
  made.bytes = bytes;
  check(vkBindBufferMemory(device_, made.buffer, made.memory, 0), "vkBindBufferMemory");
  if (properties & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT)
    check(vkMapMemory(device_, made.memory, 0, bytes, 0, &made.mapped), "vkMapMemory");
  return made;
}

void ApplicationVulkan::destroy(OwnedBuffer& buffer) {
  if (buffer.memory) vkFreeMemory(device_, buffer.memory, nullptr);
  if (buffer.buffer) vkDestroyBuffer(device_, buffer.buffer, nullptr);
  buffer = OwnedBuffer{};
}

ApplicationVulkan::CameraFrame ApplicationVulkan::upload_camera_frame(const std::vector<uint8_t>& rgba,
                                                                      const std::vector<uint16_t>& depth) {
  const VkDeviceSize colour_bytes = rgba.size(), depth_bytes = (depth.size() * 2 + 3) / 4 * 4;
  const VkMemoryPropertyFlags host = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  if (camera_staging_.bytes < colour_bytes + depth_bytes) {
    for (OwnedBuffer* buffer : {&camera_staging_, &camera_colour_, &camera_depth_}) destroy(*buffer);
    camera_staging_ = make_buffer(colour_bytes + depth_bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, host, "camera staging");
    const VkBufferUsageFlags usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    camera_colour_ = make_buffer(colour_bytes, usage, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, "camera colour");
    camera_depth_ = make_buffer(depth_bytes, usage, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, "camera depth");
  }
  std::memcpy(camera_staging_.mapped, rgba.data(), colour_bytes);
  std::memcpy(static_cast<char*>(camera_staging_.mapped) + colour_bytes, depth.data(), depth.size() * 2);
  VkCommandBuffer commands = begin_commands(camera_commands_);
  const VkBufferCopy colour_copy{0, 0, colour_bytes}, depth_copy{colour_bytes, 0, depth_bytes};
  vkCmdCopyBuffer(commands, camera_staging_.buffer, camera_colour_.buffer, 1, &colour_copy);
  vkCmdCopyBuffer(commands, camera_staging_.buffer, camera_depth_.buffer, 1, &depth_copy);
  submit_and_wait(commands, {}, {}, {camera_uploaded_});
  return {camera_colour_.buffer, camera_depth_.buffer, camera_uploaded_};
}

void ApplicationVulkan::create_swapchain() {
  VkSurfaceCapabilitiesKHR caps;
  check(vkGetPhysicalDeviceSurfaceCapabilitiesKHR(physical_device_, surface_, &caps), "surface capabilities");
  if (!(caps.supportedUsageFlags & VK_IMAGE_USAGE_TRANSFER_DST_BIT))
    throw std::runtime_error("the window's swapchain images cannot be copied to (no TRANSFER_DST usage)");
  uint32_t count = 0;
  vkGetPhysicalDeviceSurfaceFormatsKHR(physical_device_, surface_, &count, nullptr);
  std::vector<VkSurfaceFormatKHR> formats(count);
  vkGetPhysicalDeviceSurfaceFormatsKHR(physical_device_, surface_, &count, formats.data());
  // The picture is copied byte for byte, blue first: only a BGRA format takes it unchanged.
  const auto format = std::find_if(formats.begin(), formats.end(), [](const VkSurfaceFormatKHR& f) {
    return f.format == VK_FORMAT_B8G8R8A8_UNORM || f.format == VK_FORMAT_B8G8R8A8_SRGB;
  });
  if (format == formats.end()) throw std::runtime_error("the window offers no B8G8R8A8 swapchain format");
  swapchain_format_ = format->format;
  int width = 0, height = 0;
  glfwGetFramebufferSize(window_, &width, &height);
  extent_ = caps.currentExtent;
  if (extent_.width == UINT32_MAX)
    extent_ = {std::clamp(uint32_t(width), caps.minImageExtent.width, caps.maxImageExtent.width),
               std::clamp(uint32_t(height), caps.minImageExtent.height, caps.maxImageExtent.height)};
  VkSwapchainCreateInfoKHR info{VK_STRUCTURE_TYPE_SWAPCHAIN_CREATE_INFO_KHR};
  info.surface = surface_;
  info.minImageCount = caps.maxImageCount ? std::min(caps.minImageCount + 1, caps.maxImageCount) : caps.minImageCount + 1;
  info.imageFormat = format->format;
  info.imageColorSpace = format->colorSpace;
  info.imageExtent = extent_;
  info.imageArrayLayers = 1;
  info.imageUsage = VK_IMAGE_USAGE_TRANSFER_DST_BIT;
  info.imageSharingMode = VK_SHARING_MODE_EXCLUSIVE;
  info.preTransform = caps.currentTransform;
  info.compositeAlpha = VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR;
  if (!(caps.supportedCompositeAlpha & VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR))
    info.compositeAlpha = static_cast<VkCompositeAlphaFlagBitsKHR>(caps.supportedCompositeAlpha & -caps.supportedCompositeAlpha);
  info.presentMode = VK_PRESENT_MODE_FIFO_KHR;  // the one every device supports
  info.clipped = VK_TRUE;
  check(vkCreateSwapchainKHR(device_, &info, nullptr, &swapchain_), "vkCreateSwapchainKHR");
  vkGetSwapchainImagesKHR(device_, swapchain_, &count, nullptr);
  images_.resize(count);
  vkGetSwapchainImagesKHR(device_, swapchain_, &count, images_.data());
  VkSemaphoreCreateInfo semaphore_info{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
  render_finished_.assign(count, VK_NULL_HANDLE);
  for (VkSemaphore& semaphore : render_finished_)
    check(vkCreateSemaphore(device_, &semaphore_info, nullptr, &semaphore), "vkCreateSemaphore");
}

void ApplicationVulkan::destroy_swapchain() {
  for (VkSemaphore semaphore : render_finished_) vkDestroySemaphore(device_, semaphore, nullptr);
  render_finished_.clear();
  images_.clear();
  if (swapchain_) vkDestroySwapchainKHR(device_, swapchain_, nullptr);
  swapchain_ = VK_NULL_HANDLE;
}

gpu::AdoptedDevice ApplicationVulkan::adopted() {
  gpu::AdoptedDevice adopted;
  adopted.get_instance_proc_addr = vkGetInstanceProcAddr;
  adopted.instance = instance_;
  adopted.physical_device = physical_device_;
  adopted.device = device_;
  adopted.queue = queue_;
  adopted.queue_family = queue_family_;
  adopted.float_atomic_add_enabled = float_atomics_;
  adopted.queue_lock = [this](bool lock) { lock ? queue_mutex_.lock() : queue_mutex_.unlock(); };
  return adopted;
}

VkCommandBuffer ApplicationVulkan::begin_commands(VkCommandBuffer commands) {
  check(vkResetCommandBuffer(commands, 0), "vkResetCommandBuffer");
  VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  check(vkBeginCommandBuffer(commands, &begin), "vkBeginCommandBuffer");
  return commands;
}

void ApplicationVulkan::submit_and_wait(VkCommandBuffer commands, const std::vector<VkSemaphore>& wait,
                                        const std::vector<VkPipelineStageFlags>& stages,
                                        const std::vector<VkSemaphore>& signal) {
  check(vkEndCommandBuffer(commands), "vkEndCommandBuffer");
  VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  submit.waitSemaphoreCount = static_cast<uint32_t>(wait.size());
  submit.pWaitSemaphores = wait.data();
  submit.pWaitDstStageMask = stages.data();
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &commands;
  submit.signalSemaphoreCount = static_cast<uint32_t>(signal.size());
  submit.pSignalSemaphores = signal.data();
  {
    std::lock_guard lock(queue_mutex_);
    check(vkQueueSubmit(queue_, 1, &submit, fence_), "vkQueueSubmit");
  }
  check(vkWaitForFences(device_, 1, &fence_, VK_TRUE, UINT64_MAX), "vkWaitForFences");
  check(vkResetFences(device_, 1, &fence_), "vkResetFences");
}

void ApplicationVulkan::submit_slaim_batch(gpu::Recorder& recorder, const std::function<void(gpu::Recorder&)>& record,
                                           bool last) {
  recorder.begin(begin_commands(slaim_commands_));
  record(recorder);
  recorder.end();
  // The presentation waits for the view through this semaphore; headless, nothing would wait for it.
  const bool signal = last && window_ && !view_done_signalled_;
  submit_and_wait(slaim_commands_, {}, {}, signal ? std::vector<VkSemaphore>{view_done_} : std::vector<VkSemaphore>{});
  view_done_signalled_ = view_done_signalled_ || signal;
  ++slaim_batches_;
}

void ApplicationVulkan::present(const cv::Mat& bgra) {
  if (!window_) throw std::logic_error("present() without a window");
  if (bgra.type() != CV_8UC4 || !bgra.isContinuous()) throw std::logic_error("present() takes a continuous BGRA picture");
  const VkDeviceSize bytes = VkDeviceSize(bgra.total()) * 4;
  if (bytes > picture_staging_.bytes) {
    destroy(picture_staging_);
    picture_staging_ = make_buffer(bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT,
                                   VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT, "picture");
  }
  std::memcpy(picture_staging_.mapped, bgra.data, bytes);

  uint32_t index = 0;
  VkResult acquired = vkAcquireNextImageKHR(device_, swapchain_, UINT64_MAX, image_acquired_, VK_NULL_HANDLE, &index);
  if (acquired == VK_ERROR_OUT_OF_DATE_KHR) {
    // The window changed under us (a window manager resized it): a new swapchain, and the
    // frame is shown from the next one on.
    vkDeviceWaitIdle(device_);
    destroy_swapchain();
    create_swapchain();
    return;
  }
  if (acquired != VK_SUBOPTIMAL_KHR) check(acquired, "vkAcquireNextImageKHR");

  VkCommandBuffer commands = begin_commands(present_commands_);
  const VkImage image = images_[index];
  VkImageMemoryBarrier to_copy =
      image_barrier(image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 0, VK_ACCESS_TRANSFER_WRITE_BIT);
  vkCmdPipelineBarrier(commands, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 0, nullptr, 0, nullptr,
                       1, &to_copy);
  // Where the window is not the picture's size, black around the part that fits.
  const VkClearColorValue black{{0.0f, 0.0f, 0.0f, 1.0f}};
  const VkImageSubresourceRange range{VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  const uint32_t copy_width = std::min<uint32_t>(extent_.width, bgra.cols);
  const uint32_t copy_height = std::min<uint32_t>(extent_.height, bgra.rows);
  if (copy_width < extent_.width || copy_height < extent_.height) {
    vkCmdClearColorImage(commands, image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, &black, 1, &range);
    VkImageMemoryBarrier after_clear = image_barrier(image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                                                     VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_ACCESS_TRANSFER_WRITE_BIT,
                                                     VK_ACCESS_TRANSFER_WRITE_BIT);
    vkCmdPipelineBarrier(commands, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 0, nullptr, 0,
                         nullptr, 1, &after_clear);
  }
  VkBufferImageCopy region{};
  region.bufferRowLength = uint32_t(bgra.cols);
  region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
  region.imageExtent = {copy_width, copy_height, 1};
  vkCmdCopyBufferToImage(commands, picture_staging_.buffer, image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &region);
  VkImageMemoryBarrier to_present = image_barrier(image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                                                  VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, VK_ACCESS_TRANSFER_WRITE_BIT, 0);
  vkCmdPipelineBarrier(commands, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, 0, 0, nullptr, 0,
                       nullptr, 1, &to_present);
  std::vector<VkSemaphore> wait{image_acquired_};
  std::vector<VkPipelineStageFlags> stages{VK_PIPELINE_STAGE_TRANSFER_BIT};
  if (view_done_signalled_) {
    wait.push_back(view_done_);
    stages.push_back(VK_PIPELINE_STAGE_TRANSFER_BIT);
  }
  submit_and_wait(commands, wait, stages, {render_finished_[index]});
  view_done_signalled_ = false;

  VkPresentInfoKHR present{VK_STRUCTURE_TYPE_PRESENT_INFO_KHR};
  present.waitSemaphoreCount = 1;
  present.pWaitSemaphores = &render_finished_[index];
  present.swapchainCount = 1;
  present.pSwapchains = &swapchain_;
  present.pImageIndices = &index;
  VkResult presented;
  {
    std::lock_guard lock(queue_mutex_);
    presented = vkQueuePresentKHR(queue_, &present);
  }
  if (presented == VK_ERROR_OUT_OF_DATE_KHR || presented == VK_SUBOPTIMAL_KHR) {
    vkDeviceWaitIdle(device_);
    destroy_swapchain();
    create_swapchain();
  } else {
    check(presented, "vkQueuePresentKHR");
  }
}

bool ApplicationVulkan::poll_window() {
  if (!window_) return true;
  glfwPollEvents();
  return !glfwWindowShouldClose(window_);
}

}  // namespace slaim::viewer
