#pragma once
// The viewer's own Vulkan objects, made as any graphics application makes them: instance (with
// the validation layer when asked, reporting into the viewer's own messenger), device, one
// queue that computes and presents, and, with a window, a GLFW window, its surface and
// swapchain. slaim adopts the device; its work goes into this class's command buffers and is
// joined to the presentation through this class's semaphores.
#include <vulkan/vulkan.h>

#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/recorder.hpp"

struct GLFWwindow;

namespace slaim::viewer {

// Validation warnings and errors heard by the viewer's messenger; outlives the Vulkan objects,
// whose destruction the layer reports on too.
struct ValidationLog {
  std::atomic<uint64_t> messages{0};
};

struct WindowOptions {
  int width = 0, height = 0;
  std::string title;
};

class ApplicationVulkan {
 public:
  // No `window`: headless, without surface or swapchain extensions.
  ApplicationVulkan(bool validate, ValidationLog& log, const std::optional<WindowOptions>& window);
  ~ApplicationVulkan();
  ApplicationVulkan(const ApplicationVulkan&) = delete;
  ApplicationVulkan& operator=(const ApplicationVulkan&) = delete;

  // What slaim adopts; its submissions to the shared queue take `queue_mutex_`.
  gpu::AdoptedDevice adopted();
  const std::string& device_name() const { return device_name_; }
  bool has_window() const { return window_ != nullptr; }

  // One batch of slaim's work (slam::ViewRenderer::BatchSubmitter): recorded by `recorder`
  // into the application's command buffer, submitted with the application's fence and waited
  // for. With a window, the view's last batch signals the semaphore the presentation waits on.
  void submit_slaim_batch(gpu::Recorder& recorder, const std::function<void(gpu::Recorder&)>& record, bool last);
  uint64_t slaim_batches() const { return slaim_batches_; }

  // The camera's frame on the device, as a capture pipeline would hand it on: RGBA8 colour and
  // uint16 depth in device-local buffers, written by a copy in the application's command buffer
  // from host staging. The copy signals `uploaded`, which slaim's read of the frame waits for
  // (slam::DeviceFrame::ready). The buffers are reused by the next upload.
  struct CameraFrame {
    VkBuffer colour = VK_NULL_HANDLE, depth = VK_NULL_HANDLE;
    VkSemaphore uploaded = VK_NULL_HANDLE;
  };
  CameraFrame upload_camera_frame(const std::vector<uint8_t>& rgba, const std::vector<uint16_t>& depth);

  // Copies `bgra` (8-bit, 4 channels, the window's size) into the next swapchain image and
  // presents it: the copy waits for the image and for slaim's view and signals the semaphore the
  // presentation waits on.
  void present(const cv::Mat& bgra);
  // Handles window events; false once the user has closed the window.
  bool poll_window();

 private:
  // Destroys what was made, in reverse; also for a constructor that throws half-way.
  void release();
  void create_instance(bool validate, const std::optional<WindowOptions>& window);
  void pick_device();
  void create_device();
  void create_swapchain();
  void destroy_swapchain();
  void create_frame_objects();
  VkCommandBuffer begin_commands(VkCommandBuffer commands);
  // A buffer of `bytes` with its own memory of the given properties.
  struct OwnedBuffer {
    VkBuffer buffer = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    void* mapped = nullptr;  // host-visible memory only
    VkDeviceSize bytes = 0;
  };
  OwnedBuffer make_buffer(VkDeviceSize bytes, VkBufferUsageFlags usage, VkMemoryPropertyFlags properties,
                          const char* what);
  void destroy(OwnedBuffer& buffer);
  void submit_and_wait(VkCommandBuffer commands, const std::vector<VkSemaphore>& wait,
                       const std::vector<VkPipelineStageFlags>& stages, const std::vector<VkSemaphore>& signal);

  ValidationLog& log_;
  std::mutex queue_mutex_;
  bool glfw_initialised_ = false;
  GLFWwindow* window_ = nullptr;
  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  VkSurfaceKHR surface_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_device_ = VK_NULL_HANDLE;
  std::string device_name_;
  uint32_t queue_family_ = 0;
  bool float_atomics_ = false, shared_float_atomics_ = false;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  VkCommandPool pool_ = VK_NULL_HANDLE;
  VkCommandBuffer slaim_commands_ = VK_NULL_HANDLE, present_commands_ = VK_NULL_HANDLE, camera_commands_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  VkSemaphore view_done_ = VK_NULL_HANDLE, image_acquired_ = VK_NULL_HANDLE;
  bool view_done_signalled_ = false;
  uint64_t slaim_batches_ = 0;
  // The picture on its way to the swapchain: host-visible, coherent.
  OwnedBuffer picture_staging_;
  // The camera's frame: host staging, and the device-local buffers slaim reads.
  OwnedBuffer camera_staging_, camera_colour_, camera_depth_;
  VkSemaphore camera_uploaded_ = VK_NULL_HANDLE;
  VkSwapchainKHR swapchain_ = VK_NULL_HANDLE;
  VkFormat swapchain_format_ = VK_FORMAT_UNDEFINED;
  VkExtent2D extent_{};
  std::vector<VkImage> images_;
  // One per swapchain image: a presentation may still wait on its semaphore when the next frame begins.
  std::vector<VkSemaphore> render_finished_;
};

}  // namespace slaim::viewer
