// slaim inside an application that owns its Vulkan instance, device and queue: the
// application makes them with the Vulkan API (linked against the loader, validation layer on),
// hands them to a slaim Context, and submits slaim's work with its own semaphores and fences.
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/context.hpp"
#include "slaim/gpu/primitives.hpp"
#include "slaim/gpu/recorder.hpp"
#include "support/gpu_test.hpp"

// tests/install/consumer/embedding_example.cpp, the README's embedding example.
float sum_in_application_frame(slaim::gpu::AdoptedDevice device, std::mutex& queue_mutex, VkCommandBuffer frame,
                               VkSemaphore slaim_done, VkFence frame_done, const std::vector<float>& values);

namespace slaim::gpu {
namespace {

void check(VkResult result, const char* what) {
  if (result != VK_SUCCESS) throw std::runtime_error(std::string(what) + " failed: " + std::to_string(result));
}

VKAPI_ATTR VkBool32 VKAPI_CALL collect_message(VkDebugUtilsMessageSeverityFlagBitsEXT, VkDebugUtilsMessageTypeFlagsEXT,
                                               const VkDebugUtilsMessengerCallbackDataEXT* data, void* messages) {
  static_cast<std::vector<std::string>*>(messages)->push_back(data->pMessage ? data->pMessage : "");
  return VK_FALSE;
}

// What a graphics application holds: an instance with the validation layer (synchronization
// validation on) reporting into `messages`, a Vulkan 1.2 device with timeline semaphores, one
// compute queue, a command pool and a small host-visible buffer of its own. Destroys it all.
class ApplicationDevice {
 public:
  explicit ApplicationDevice(std::vector<std::string>& messages) {
    test::select_test_driver();
    VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
    app.pApplicationName = "application";
    app.apiVersion = VK_API_VERSION_1_2;
    const char* layer = "VK_LAYER_KHRONOS_validation";
    const char* extensions[] = {VK_EXT_DEBUG_UTILS_EXTENSION_NAME, VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME};
    VkDebugUtilsMessengerCreateInfoEXT messenger_info{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
    messenger_info.messageSeverity =
        VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
    messenger_info.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT |
                                 VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                                 VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
    messenger_info.pfnUserCallback = collect_message;
    messenger_info.pUserData = &messages;
    const VkValidationFeatureEnableEXT synchronization = VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT;
    VkValidationFeaturesEXT features{VK_STRUCTURE_TYPE_VALIDATION_FEATURES_EXT};
    features.enabledValidationFeatureCount = 1;
    features.pEnabledValidationFeatures = &synchronization;
    features.pNext = &messenger_info;
    VkInstanceCreateInfo instance_info{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
    instance_info.pNext = &features;
    instance_info.pApplicationInfo = &app;
    instance_info.enabledLayerCount = 1;
    instance_info.ppEnabledLayerNames = &layer;
    instance_info.enabledExtensionCount = 2;
    instance_info.ppEnabledExtensionNames = extensions;
    check(vkCreateInstance(&instance_info, nullptr, &instance), "vkCreateInstance");
    auto create_messenger = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance, "vkCreateDebugUtilsMessengerEXT"));
    check(create_messenger(instance, &messenger_info, nullptr, &messenger), "vkCreateDebugUtilsMessengerEXT");

    uint32_t count = 1;
    VkResult listed = vkEnumeratePhysicalDevices(instance, &count, &physical_device);
    if (listed != VK_INCOMPLETE) check(listed, "vkEnumeratePhysicalDevices");
    if (count == 0) throw std::runtime_error("no Vulkan device");
    vkGetPhysicalDeviceQueueFamilyProperties(physical_device, &count, nullptr);
    std::vector<VkQueueFamilyProperties> families(count);
    vkGetPhysicalDeviceQueueFamilyProperties(physical_device, &count, families.data());
    while (queue_family < count && !(families[queue_family].queueFlags & VK_QUEUE_COMPUTE_BIT)) ++queue_family;
    if (queue_family == count) throw std::runtime_error("no compute queue");

    const float priority = 1.0f;
    VkDeviceQueueCreateInfo queue_info{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    queue_info.queueFamilyIndex = queue_family;
    queue_info.queueCount = 1;
    queue_info.pQueuePriorities = &priority;
    VkPhysicalDeviceVulkan12Features vulkan12{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
    vulkan12.timelineSemaphore = VK_TRUE;
    VkDeviceCreateInfo device_info{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    device_info.pNext = &vulkan12;
    device_info.queueCreateInfoCount = 1;
    device_info.pQueueCreateInfos = &queue_info;
    check(vkCreateDevice(physical_device, &device_info, nullptr, &device), "vkCreateDevice");
    vkGetDeviceQueue(device, queue_family, 0, &queue);

    VkCommandPoolCreateInfo pool_info{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pool_info.queueFamilyIndex = queue_family;
    check(vkCreateCommandPool(device, &pool_info, nullptr, &pool), "vkCreateCommandPool");

    VkBufferCreateInfo buffer_info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    buffer_info.size = kBufferBytes;
    buffer_info.usage = VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    check(vkCreateBuffer(device, &buffer_info, nullptr, &buffer), "vkCreateBuffer");
    VkMemoryRequirements requirements;
    vkGetBufferMemoryRequirements(device, buffer, &requirements);
    VkPhysicalDeviceMemoryProperties memory_properties;
    vkGetPhysicalDeviceMemoryProperties(physical_device, &memory_properties);
    const VkMemoryPropertyFlags host = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    uint32_t type = 0;
    while (type < memory_properties.memoryTypeCount &&
           (!(requirements.memoryTypeBits & (1u << type)) ||
            (memory_properties.memoryTypes[type].propertyFlags & host) != host))
      ++type;
    if (type == memory_properties.memoryTypeCount) throw std::runtime_error("no host-visible memory");
    VkMemoryAllocateInfo allocate{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    allocate.allocationSize = requirements.size;
    allocate.memoryTypeIndex = type;
    check(vkAllocateMemory(device, &allocate, nullptr, &memory), "vkAllocateMemory");
    check(vkBindBufferMemory(device, buffer, memory, 0), "vkBindBufferMemory");
    check(vkMapMemory(device, memory, 0, kBufferBytes, 0, &mapped), "vkMapMemory");
  }

  ~ApplicationDevice() {
    if (device) {
      vkDeviceWaitIdle(device);
      for (VkSemaphore semaphore : semaphores_) vkDestroySemaphore(device, semaphore, nullptr);
      for (VkFence fence : fences_) vkDestroyFence(device, fence, nullptr);
      if (buffer) vkDestroyBuffer(device, buffer, nullptr);
      if (memory) vkFreeMemory(device, memory, nullptr);
      if (pool) vkDestroyCommandPool(device, pool, nullptr);
      vkDestroyDevice(device, nullptr);
    }
    if (messenger) {
      auto destroy_messenger = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
          vkGetInstanceProcAddr(instance, "vkDestroyDebugUtilsMessengerEXT"));
      destroy_messenger(instance, messenger, nullptr);
    }
    if (instance) vkDestroyInstance(instance, nullptr);
  }
  ApplicationDevice(const ApplicationDevice&) = delete;
  ApplicationDevice& operator=(const ApplicationDevice&) = delete;

  // The description slaim adopts; the queue lock is the caller's to add.
  AdoptedDevice adopted() const {
    AdoptedDevice adopted;
    adopted.get_instance_proc_addr = vkGetInstanceProcAddr;
    adopted.instance = instance;
    adopted.physical_device = physical_device;
    adopted.device = device;
    adopted.queue = queue;
    adopted.queue_family = queue_family;
    return adopted;
  }

  // A command buffer in the recording state; freed with the pool.
  VkCommandBuffer begun_command_buffer() {
    VkCommandBufferAllocateInfo allocate{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    allocate.commandPool = pool;
    allocate.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    allocate.commandBufferCount = 1;
    VkCommandBuffer commands = VK_NULL_HANDLE;
    check(vkAllocateCommandBuffers(device, &allocate, &commands), "vkAllocateCommandBuffers");
    VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    check(vkBeginCommandBuffer(commands, &begin), "vkBeginCommandBuffer");
    return commands;
  }

  VkSemaphore semaphore(VkSemaphoreType type = VK_SEMAPHORE_TYPE_BINARY) {
    VkSemaphoreTypeCreateInfo type_info{VK_STRUCTURE_TYPE_SEMAPHORE_TYPE_CREATE_INFO};
    type_info.semaphoreType = type;
    VkSemaphoreCreateInfo info{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
    info.pNext = &type_info;
    VkSemaphore semaphore = VK_NULL_HANDLE;
    check(vkCreateSemaphore(device, &info, nullptr, &semaphore), "vkCreateSemaphore");
    semaphores_.push_back(semaphore);
    return semaphore;
  }

  VkFence fence() {
    VkFenceCreateInfo info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    VkFence fence = VK_NULL_HANDLE;
    check(vkCreateFence(device, &info, nullptr, &fence), "vkCreateFence");
    fences_.push_back(fence);
    return fence;
  }

  // Ends `commands` and submits it, waiting for `wait` at `stage` where given.
  void submit(VkCommandBuffer commands, VkSemaphore wait, VkPipelineStageFlags stage, VkFence done) {
    check(vkEndCommandBuffer(commands), "vkEndCommandBuffer");
    VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
    submit.waitSemaphoreCount = wait ? 1 : 0;
    submit.pWaitSemaphores = &wait;
    submit.pWaitDstStageMask = &stage;
    submit.commandBufferCount = 1;
    submit.pCommandBuffers = &commands;
    std::lock_guard lock(queue_mutex);
    check(vkQueueSubmit(queue, 1, &submit, done), "vkQueueSubmit");
  }

  void wait(VkFence fence) const { check(vkWaitForFences(device, 1, &fence, VK_TRUE, UINT64_MAX), "vkWaitForFences"); }

  // Makes the application's transfer writes to its buffer visible to the host.
  void barrier_to_host(VkCommandBuffer commands) const {
    VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    barrier.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    barrier.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(commands, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &barrier, 0,
                         nullptr, 0, nullptr);
  }

  template <class T>
  T read(uint32_t index) const {
    T value;
    std::memcpy(&value, static_cast<const char*>(mapped) + index * sizeof(T), sizeof(T));
    return value;
  }

  static constexpr VkDeviceSize kBufferBytes = 256;
  VkInstance instance = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger = VK_NULL_HANDLE;
  VkPhysicalDevice physical_device = VK_NULL_HANDLE;
  uint32_t queue_family = 0;
  VkDevice device = VK_NULL_HANDLE;
  VkQueue queue = VK_NULL_HANDLE;
  // The application's own submissions hold it too: the queue is shared with slaim.
  std::mutex queue_mutex;
  VkCommandPool pool = VK_NULL_HANDLE;
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceMemory memory = VK_NULL_HANDLE;
  void* mapped = nullptr;

 private:
  std::vector<VkSemaphore> semaphores_;
  std::vector<VkFence> fences_;
};

void expect_no_messages(const std::vector<std::string>& messages) {
  for (const std::string& message : messages) ADD_FAILURE() << "Vulkan validation: " << message;
}

// Counts the lock and unlock calls slaim makes on the application's queue mutex.
struct CountingQueueLock {
  std::mutex& mutex;
  int locks = 0, unlocks = 0;
  std::function<void(bool)> callback() {
    return [this](bool lock) {
      if (lock) {
        mutex.lock();
        ++locks;
      } else {
        ++unlocks;
        mutex.unlock();
      }
    };
  }
};

TEST(Embedding, TheApplicationsValidationLayerReportsAMissingBarrier) {
  // The tests below pass on an empty message list: it must be able to fill.
  std::vector<std::string> messages;
  {
    ApplicationDevice app(messages);
    VkFence done = app.fence();
    VkCommandBuffer commands = app.begun_command_buffer();
    vkCmdFillBuffer(commands, app.buffer, 0, ApplicationDevice::kBufferBytes, 1u);
    vkCmdFillBuffer(commands, app.buffer, 0, ApplicationDevice::kBufferBytes, 2u);
    app.submit(commands, VK_NULL_HANDLE, 0, done);
    app.wait(done);
  }
  ASSERT_FALSE(messages.empty()) << "synchronization validation is off in the application's instance";
  EXPECT_NE(messages.front().find("SYNC-HAZARD-WRITE"), std::string::npos) << messages.front();
}

TEST(Embedding, SlaimRecordsIntoTheApplicationsCommandBufferAndSubmitsUnderItsQueueLock) {
  std::vector<std::string> messages;
  {
    ApplicationDevice app(messages);
    CountingQueueLock queue_lock{app.queue_mutex};
    VkSemaphore values_ready = app.semaphore(), slaim_done = app.semaphore();
    VkFence slaim_frame_done = app.fence(), copy_done = app.fence(), after_slaim = app.fence();
    // More values than one reduction group takes, so the reduction is several dispatches.
    constexpr uint32_t kCount = 3 * Primitives::kReduceItemsPerGroup + 17;
    std::vector<float> values(kCount);
    double expected = 0;
    for (uint32_t i = 0; i < kCount; ++i) expected += values[i] = static_cast<float>(i % 7);
    {
      AdoptedDevice adopted = app.adopted();
      adopted.queue_lock = queue_lock.callback();
      Context context(adopted);
      EXPECT_FALSE(context.owns_device());
      Primitives primitives(context);
      Buffer staged(context, kCount * sizeof(float), "staged"), input(context, kCount * sizeof(float), "values");
      Buffer sum(context, sizeof(float), "sum"), scratch(context, Primitives::reduce_scratch_bytes(kCount), "scratch");
      staged.upload(values);

      // slaim's own command buffer on the shared queue: copies the values, signals the
      // application's semaphore.
      Recorder own(context);
      own.begin();
      own.copy(staged, input);
      own.end();
      const int locks_before = queue_lock.locks;
      own.submit({.signal = {values_ready}});
      EXPECT_EQ(queue_lock.locks - locks_before, 1) << "one submission, one lock";
      EXPECT_EQ(queue_lock.locks, queue_lock.unlocks);

      // slaim's reduction in the application's command buffer, which waits for the copy.
      VkCommandBuffer frame = app.begun_command_buffer();
      Recorder recorder(context);
      recorder.begin(frame);
      EXPECT_TRUE(recorder.records_into_application_buffer());
      primitives.reduce_sum(recorder, input, kCount, sum, scratch);
      recorder.end();
      EXPECT_FALSE(recorder.recording());
      VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
      const VkPipelineStageFlags compute = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT;
      submit.waitSemaphoreCount = 1;
      submit.pWaitSemaphores = &values_ready;
      submit.pWaitDstStageMask = &compute;
      submit.commandBufferCount = 1;
      submit.pCommandBuffers = &frame;
      submit.signalSemaphoreCount = 1;
      submit.pSignalSemaphores = &slaim_done;
      ASSERT_EQ(vkEndCommandBuffer(frame), VK_SUCCESS);
      {
        std::lock_guard lock(app.queue_mutex);
        ASSERT_EQ(vkQueueSubmit(app.queue, 1, &submit, slaim_frame_done), VK_SUCCESS);
      }

      // The application's next submission waits for slaim's and copies the sum into its buffer.
      VkCommandBuffer copy = app.begun_command_buffer();
      const VkBufferCopy region{0, 0, sizeof(float)};
      vkCmdCopyBuffer(copy, sum.handle(), app.buffer, 1, &region);
      app.barrier_to_host(copy);
      app.submit(copy, slaim_done, VK_PIPELINE_STAGE_TRANSFER_BIT, copy_done);
      own.wait();
      app.wait(slaim_frame_done);
      app.wait(copy_done);
      EXPECT_EQ(app.read<float>(0), static_cast<float>(expected));
      EXPECT_EQ(queue_lock.locks, queue_lock.unlocks);
    }
    // slaim is gone; the application's device and queue work on.
    VkCommandBuffer after = app.begun_command_buffer();
    vkCmdFillBuffer(after, app.buffer, 0, ApplicationDevice::kBufferBytes, 0xA5A5A5A5u);
    app.barrier_to_host(after);
    app.submit(after, VK_NULL_HANDLE, 0, after_slaim);
    app.wait(after_slaim);
    EXPECT_EQ(app.read<uint32_t>(0), 0xA5A5A5A5u);
  }
  // Includes what the layer says when the application destroys its device: objects slaim left.
  expect_no_messages(messages);
}

TEST(Embedding, DestroyingTheContextDoesNotWaitForTheApplicationsWork) {
  std::vector<std::string> messages;
  {
    ApplicationDevice app(messages);
    VkSemaphore gate = app.semaphore(VK_SEMAPHORE_TYPE_TIMELINE);
    VkFence done = app.fence();
    auto context = std::make_unique<Context>(app.adopted());
    {
      Buffer buffer(*context, 64, "work");
      Recorder recorder(*context);
      recorder.begin();
      recorder.fill(buffer, 7u);
      recorder.submit_and_wait();
      EXPECT_EQ(buffer.download<uint32_t>()[0], 7u);
    }
    // The application's batch waits on the host to open the gate, which happens after the
    // context is gone: a context that waits for the device to go idle waits for ever.
    const uint64_t open = 1;
    VkTimelineSemaphoreSubmitInfo timeline{VK_STRUCTURE_TYPE_TIMELINE_SEMAPHORE_SUBMIT_INFO};
    timeline.waitSemaphoreValueCount = 1;
    timeline.pWaitSemaphoreValues = &open;
    const VkPipelineStageFlags stage = VK_PIPELINE_STAGE_ALL_COMMANDS_BIT;
    VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
    submit.pNext = &timeline;
    submit.waitSemaphoreCount = 1;
    submit.pWaitSemaphores = &gate;
    submit.pWaitDstStageMask = &stage;
    ASSERT_EQ(vkQueueSubmit(app.queue, 1, &submit, done), VK_SUCCESS);

    auto destroyed = std::async(std::launch::async, [&] { context.reset(); });
    const bool returned = destroyed.wait_for(std::chrono::seconds(10)) == std::future_status::ready;
    VkSemaphoreSignalInfo signal{VK_STRUCTURE_TYPE_SEMAPHORE_SIGNAL_INFO};
    signal.semaphore = gate;
    signal.value = open;
    ASSERT_EQ(vkSignalSemaphore(app.device, &signal), VK_SUCCESS);
    destroyed.get();
    EXPECT_TRUE(returned) << "~Context waited for the application's pending work";
    app.wait(done);
  }
  expect_no_messages(messages);
}

TEST(Embedding, OwnSubmissionsWaitForAndSignalTheApplicationsSemaphoresAndFence) {
  std::vector<std::string> messages;
  {
    ApplicationDevice app(messages);
    CountingQueueLock queue_lock{app.queue_mutex};
    VkSemaphore filled = app.semaphore();
    VkFence copied = app.fence();
    AdoptedDevice adopted = app.adopted();
    adopted.queue_lock = queue_lock.callback();
    Context context(adopted);
    Buffer a(context, 64, "a"), b(context, 64, "b");
    const int locks_before = queue_lock.locks;
    context.run_now([&](VkCommandBuffer commands) { vkCmdFillBuffer(commands, b.handle(), 0, 64, 5u); });
    EXPECT_EQ(queue_lock.locks - locks_before, 1) << "run_now() submits under the lock";
    EXPECT_EQ(b.download<uint32_t>()[0], 5u);
    Recorder first(context), second(context);
    first.begin();
    first.fill(a, 0x01020304u);
    first.end();
    EXPECT_THROW(first.wait(), std::logic_error);
    first.submit({.signal = {filled}});
    second.begin();
    second.timestamp("start");
    second.copy(a, b);
    second.timestamp("end");
    EXPECT_THROW(second.submit(), std::logic_error) << "submit() before end()";
    second.end();
    second.submit({.wait = {{filled, VK_PIPELINE_STAGE_TRANSFER_BIT}}, .fence = copied});
    app.wait(copied);
    second.wait();
    EXPECT_EQ(b.download<uint32_t>()[15], 0x01020304u);
    if (context.caps().timestamps) {
      ASSERT_EQ(second.timestamps_ms().size(), 2u);
      EXPECT_EQ(second.timestamps_ms()[1].first, "end");
      EXPECT_GE(second.timestamps_ms()[1].second, 0.0);
    }
    EXPECT_EQ(queue_lock.locks, queue_lock.unlocks);
    EXPECT_GE(queue_lock.locks, 2);
    // `first` was never waited for: its destruction waits for its own fence.
  }
  expect_no_messages(messages);
}

TEST(Embedding, MisuseOfTheApplicationsCommandBufferIsNamed) {
  std::vector<std::string> messages;
  {
    ApplicationDevice app(messages);
    Context context(app.adopted());
    Buffer buffer(context, 64, "buffer");
    Recorder recorder(context);
    EXPECT_THROW(recorder.begin(VK_NULL_HANDLE), std::invalid_argument);
    VkCommandBuffer frame = app.begun_command_buffer();
    recorder.begin(frame);
    recorder.timestamp("not taken");
    recorder.fill(buffer, 3u);
    try {
      recorder.submit_and_wait();
      ADD_FAILURE() << "expected an error";
    } catch (const std::logic_error& e) {
      EXPECT_NE(std::string(e.what()).find("the application submits it"), std::string::npos) << e.what();
    }
    recorder.end();
    EXPECT_THROW(recorder.submit(), std::logic_error);
    VkFence done = app.fence();
    app.submit(frame, VK_NULL_HANDLE, 0, done);
    app.wait(done);
    EXPECT_EQ(buffer.download<uint32_t>()[0], 3u);
    EXPECT_TRUE(recorder.timestamps_ms().empty());
  }
  expect_no_messages(messages);
}

TEST(Embedding, TheReadmeExampleSumsInTheApplicationsFrame) {
  std::vector<std::string> messages;
  {
    ApplicationDevice app(messages);
    VkSemaphore slaim_done = app.semaphore();
    VkFence frame_done = app.fence(), next_done = app.fence();
    std::vector<float> values(5000);
    double expected = 0;
    for (size_t i = 0; i < values.size(); ++i) expected += values[i] = static_cast<float>(i % 3);
    const float sum =
        sum_in_application_frame(app.adopted(), app.queue_mutex, app.begun_command_buffer(), slaim_done, frame_done, values);
    EXPECT_EQ(sum, static_cast<float>(expected));
    // The application's next submission waits for slaim's semaphore.
    app.submit(app.begun_command_buffer(), slaim_done, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, next_done);
    app.wait(next_done);
  }
  expect_no_messages(messages);
}

}  // namespace
}  // namespace slaim::gpu
