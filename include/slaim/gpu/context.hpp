#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <type_traits>
#include <vector>

#include "slaim/gpu/handle.hpp"
#include "slaim/gpu/kernel.hpp"
#include "slaim/gpu/vulkan_api.hpp"

namespace slaim::gpu {

// What later code must respect about the device it runs on. Every limit is queried.
struct Capabilities {
  std::string device_name;
  std::string driver_name;
  std::string driver_info;
  uint32_t api_version = 0;
  uint32_t vendor_id = 0;
  uint32_t device_id = 0;
  VkPhysicalDeviceType device_type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
  uint32_t subgroup_size = 1;
  uint64_t max_storage_buffer_range = 0;
  uint32_t max_uniform_buffer_range = 0;
  uint32_t max_texel_buffer_elements = 0;
  uint32_t max_shared_memory_bytes = 0;
  uint32_t max_push_constant_bytes = 0;
  std::array<uint32_t, 3> max_workgroup_count{};
  uint32_t max_workgroup_invocations = 0;
  uint64_t min_storage_buffer_offset_alignment = 1;
  uint64_t min_uniform_buffer_offset_alignment = 1;
  uint64_t min_texel_buffer_offset_alignment = 1;
  bool float_atomic_add_buffer = false;
  bool float_atomic_add_shared = false;
  bool timestamps = false;
  double timestamp_period_ns = 0.0;
  uint64_t device_local_bytes = 0;

  std::string device_type_name() const;
  std::string api_version_string() const;
};

struct ValidationMessage {
  VkDebugUtilsMessageSeverityFlagBitsEXT severity;
  std::string text;
};

struct ContextOptions {
  // Device index ("1") or case-insensitive name substring ("llvmpipe"). Empty: the
  // SLAIM_DEVICE environment variable, else the first discrete, integrated, virtual, CPU device.
  std::string device;
  // Enables VK_LAYER_KHRONOS_validation and records every warning and error it prints,
  // with its synchronization validation, which reports hazards between commands (a missing
  // barrier) that a device running dispatches in order, as lavapipe does, would hide.
  bool validation = false;
  // Use the compare-and-swap path for float scatter even where native float atomics exist.
  bool force_cas_atomics = false;
  // Also called with each validation message as it arrives, up to the context's destruction
  // (where the layer reports objects left undestroyed).
  std::function<void(const ValidationMessage&)> on_validation_message;
};

// An application's Vulkan objects, used without taking ownership. The application keeps them
// alive until the Context and everything made from it are destroyed, and destroys them itself.
struct AdoptedDevice {
  PFN_vkGetInstanceProcAddr get_instance_proc_addr = nullptr;  // null: the system loader
  VkInstance instance = VK_NULL_HANDLE;
  VkPhysicalDevice physical_device = VK_NULL_HANDLE;
  VkDevice device = VK_NULL_HANDLE;
  VkQueue queue = VK_NULL_HANDLE;  // must support compute
  uint32_t queue_family = 0;
  // Whether the application enabled shaderBufferFloat32AtomicAdd on its device.
  bool float_atomic_add_enabled = false;
  // For a queue the application also submits to from other threads (Vulkan requires a queue's
  // submissions to be externally synchronized): called with true before every vkQueueSubmit
  // slaim makes on `queue` and with false after it, from the thread that submits, inside
  // slaim's calls (so the application must not hold the lock when it calls slaim). Empty:
  // slaim takes no lock.
  std::function<void(bool lock)> queue_lock;
};

struct PhysicalDeviceSummary {
  uint32_t index = 0;
  Capabilities caps;
  bool has_compute_queue = false;
};

// The device and everything built on it. Not movable: buffers and kernels refer to it.
// Destroying a context that owns its device waits for the device to go idle; one that adopted
// an application's device waits for nothing: slaim's own submissions are waited for by the
// recorder that made them, and the application's work is the application's.
class Context {
 public:
  explicit Context(const ContextOptions& options = {});
  explicit Context(const AdoptedDevice& adopted, const ContextOptions& options = {});
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const VulkanFunctions& vk() const { return vk_; }
  VkInstance instance() const { return instance_.get(); }
  VkPhysicalDevice physical_device() const { return physical_device_; }
  VkDevice device() const { return device_.get(); }
  VkQueue queue() const { return queue_; }
  uint32_t queue_family() const { return queue_family_; }
  const Capabilities& caps() const { return caps_; }
  bool owns_device() const { return device_.owned(); }

  // Whether float scatter uses native atomics; kernels pick their variant by this.
  bool native_float_atomics() const { return caps_.float_atomic_add_buffer && !force_cas_atomics_; }
  // "name_native" or "name_cas", the two variants of a float-scatter shader.
  std::string atomic_variant(const std::string& shader) const;

  // The compute pipeline for a description, built on first use and shared by every module
  // that asks for the same one. Throws std::logic_error when the shader's push-constant block
  // is not exactly Push.
  template <class Push>
  KernelRef<Push> kernel(const KernelDesc& desc) {
    static_assert(std::is_trivially_copyable_v<Push> && sizeof(Push) % 4 == 0,
                  "push constants travel as raw 4-byte words");
    return KernelRef<Push>(cached_kernel(desc, sizeof(Push)));
  }

  // Every validation warning and error since the last call.
  std::vector<ValidationMessage> take_validation_messages();
  bool validation_enabled() const { return validation_enabled_; }

  // Records into a one-time command buffer, submits and waits.
  void run_now(const std::function<void(VkCommandBuffer)>& record);
  // run_now() calls so far: each is a submission and a host wait of its own (transfers to and
  // from memory the host cannot map go this way).
  uint64_t immediate_submissions() const { return immediate_submissions_; }

  // Holds the application's queue lock (AdoptedDevice::queue_lock) while alive; every
  // submission slaim makes to queue() happens under one.
  class QueueGuard {
   public:
    explicit QueueGuard(const std::function<void(bool)>& lock);
    ~QueueGuard();
    QueueGuard(const QueueGuard&) = delete;
    QueueGuard& operator=(const QueueGuard&) = delete;

   private:
    const std::function<void(bool)>& lock_;
  };
  [[nodiscard]] QueueGuard lock_queue() const { return QueueGuard(queue_lock_); }

  uint32_t find_memory_type(uint32_t type_bits, VkMemoryPropertyFlags required,
                            VkMemoryPropertyFlags preferred) const;
  VkMemoryPropertyFlags memory_type_flags(uint32_t type) const;

  // Device memory accounting, for metrics and out-of-memory messages.
  void note_allocation(int64_t bytes);
  uint64_t allocated_bytes() const { return allocated_bytes_; }
  uint64_t peak_allocated_bytes() const { return peak_allocated_bytes_; }

  void record_validation_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity, const char* text);

 private:
  void create_instance(const ContextOptions& options);
  void create_device(const ContextOptions& options);
  void query_capabilities(bool float_atomics_enabled);
  void create_one_time_objects();
  const Kernel& cached_kernel(const KernelDesc& desc, uint32_t push_constant_bytes);

  // Members are destroyed in reverse order: kernels, the one-time objects, the device, the
  // messenger (which hears about the device's destruction), the instance; the messages
  // outlive them all.
  VulkanFunctions vk_;
  bool validation_enabled_ = false;
  bool force_cas_atomics_ = false;
  std::mutex messages_mutex_;
  std::vector<ValidationMessage> messages_;
  std::function<void(const ValidationMessage&)> on_validation_message_;
  OwnedRoot<VkInstance> instance_;
  Owned<VkDebugUtilsMessengerEXT, VkInstance> messenger_;
  VkPhysicalDevice physical_device_ = VK_NULL_HANDLE;
  OwnedRoot<VkDevice> device_;
  VkQueue queue_ = VK_NULL_HANDLE;
  uint32_t queue_family_ = 0;
  std::function<void(bool)> queue_lock_;
  Capabilities caps_;
  VkPhysicalDeviceMemoryProperties memory_properties_{};
  Owned<VkCommandPool> one_time_pool_;
  Owned<VkFence> one_time_fence_;
  uint64_t immediate_submissions_ = 0;
  std::map<std::string, std::unique_ptr<Kernel>> kernels_;
  uint64_t allocated_bytes_ = 0;
  uint64_t peak_allocated_bytes_ = 0;
};

// Every device the loader reports, for `slaim devices` and selection errors.
std::vector<PhysicalDeviceSummary> list_devices();

// The index that ContextOptions::device (or SLAIM_DEVICE) selects among `devices`;
// throws UnsupportedError listing the devices when none fits.
uint32_t select_device(const std::vector<PhysicalDeviceSummary>& devices, const std::string& selector);

}  // namespace slaim::gpu
