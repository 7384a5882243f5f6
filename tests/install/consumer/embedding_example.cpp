#include <mutex>
#include <stdexcept>
#include <vector>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/primitives.hpp"

// The application owns the Vulkan objects and shares its queue with slaim under `queue_mutex`.
// slaim sums `values` inside `frame`, a command buffer the application has begun; the
// application submits it, signalling `slaim_done` for its next submission.
float sum_in_application_frame(slaim::gpu::AdoptedDevice device, std::mutex& queue_mutex, VkCommandBuffer frame,
                               VkSemaphore slaim_done, VkFence frame_done, const std::vector<float>& values) {
  device.queue_lock = [&queue_mutex](bool lock) { lock ? queue_mutex.lock() : queue_mutex.unlock(); };
  slaim::gpu::Context context(device);  // never destroys the application's objects
  const auto count = static_cast<uint32_t>(values.size());
  slaim::gpu::Buffer input(context, count * sizeof(float), "values"), sum(context, sizeof(float), "sum");
  slaim::gpu::Buffer scratch(context, slaim::gpu::Primitives::reduce_scratch_bytes(count), "scratch");
  input.upload(values);
  slaim::gpu::Primitives primitives(context);
  slaim::gpu::Recorder recorder(context);
  recorder.begin(frame);  // slaim's commands go into the application's command buffer
  primitives.reduce_sum(recorder, input, count, sum, scratch);
  recorder.end();  // a barrier; the buffer stays open for the application's own commands

  VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &frame;
  submit.signalSemaphoreCount = 1;
  submit.pSignalSemaphores = &slaim_done;
  VkResult result = vkEndCommandBuffer(frame);
  if (result == VK_SUCCESS) {
    std::lock_guard lock(queue_mutex);
    result = vkQueueSubmit(device.queue, 1, &submit, frame_done);
  }
  // The buffers, descriptor sets and pipelines the recording uses must outlive its execution.
  if (result == VK_SUCCESS) result = vkWaitForFences(device.device, 1, &frame_done, VK_TRUE, UINT64_MAX);
  if (result != VK_SUCCESS) throw std::runtime_error("submitting the frame failed: " + std::to_string(result));
  return sum.download<float>()[0];
}
