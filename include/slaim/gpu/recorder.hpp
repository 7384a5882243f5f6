#pragma once
#include <cstdint>
#include <initializer_list>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/handle.hpp"
#include "slaim/gpu/kernel.hpp"

namespace slaim::gpu {

class Context;

// A semaphore a submission waits for, and the stages that wait for it.
struct SemaphoreWait {
  VkSemaphore semaphore = VK_NULL_HANDLE;
  VkPipelineStageFlags stages = VK_PIPELINE_STAGE_ALL_COMMANDS_BIT;
};

// How a recording in the recorder's own command buffer joins an application's work on the
// queue. The recorder's own fence is signalled either way, so wait() works with or without
// `fence`.
struct SubmitInfo {
  std::vector<SemaphoreWait> wait;
  std::vector<VkSemaphore> signal;
  VkFence fence = VK_NULL_HANDLE;  // signalled too when the work has finished; must be unsignalled
};

// Records dispatches, copies and timestamps into one command buffer. Every command is
// separated from the next by a memory barrier, so recorded work runs in order; modules record
// into a caller's recorder and never submit on their own.
//
// Two ways to use it:
// - slaim's own command buffer: begin(), record, then submit_and_wait(), or end(),
//   submit(info) and wait() to wait for and signal an application's semaphores.
// - the application's command buffer: begin(commands) on a buffer the application has begun,
//   record, end() (a barrier that makes the work visible to whatever follows, the host
//   included); the application ends, submits and waits for it. The descriptor sets the
//   recording uses live in this recorder: the next begin() and the recorder's destruction
//   (and the buffers' and the context's) may come only after that work has finished, say after
//   the application's fence has signalled. Timestamps are not taken in such a recording.
class Recorder {
 public:
  explicit Recorder(Context& context, uint32_t max_timestamps = 64);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  Context& context() const { return context_; }

  // Starts a new recording into the recorder's own command buffer, after waiting for its
  // previous submission; a recording that was not submitted is discarded.
  void begin();
  // Starts a new recording into `commands`, the application's command buffer, which is in the
  // recording state (the application began it) on a queue of the context's queue family.
  void begin(VkCommandBuffer commands);
  bool recording() const { return state_ == State::recording; }
  bool records_into_application_buffer() const { return application_commands_; }

  // `bindings` are bound in binding order, one range per binding the shader declares; the
  // push struct is the one the kernel was created for.
  template <class Push>
  void dispatch(KernelRef<Push> kernel, std::initializer_list<BufferRange> bindings,
                const std::type_identity_t<Push>& push, uint32_t groups_x, uint32_t groups_y = 1,
                uint32_t groups_z = 1) {
    record_dispatch(*kernel, bindings, &push, sizeof(Push), groups_x, groups_y, groups_z);
  }

  // One invocation per item: ceil(items / local_size_x) groups, folded into a 2-D grid when
  // they exceed maxComputeWorkGroupCount[0]. Shaders use slaim_global_index() and bound-check.
  template <class Push>
  void dispatch_items(KernelRef<Push> kernel, std::initializer_list<BufferRange> bindings,
                      const std::type_identity_t<Push>& push, uint64_t items) {
    auto [x, y] = fold_groups(ceil_div(items, kernel->local_size_x()));
    record_dispatch(*kernel, bindings, &push, sizeof(Push), x, y, 1);
  }

  // Group counts read from `args` (three uint32: x, y, z) on the device.
  template <class Push>
  void dispatch_indirect(KernelRef<Push> kernel, std::initializer_list<BufferRange> bindings,
                         const std::type_identity_t<Push>& push, BufferRange args) {
    record_dispatch_indirect(*kernel, bindings, &push, sizeof(Push), args);
  }

  void copy(BufferRange source, BufferRange destination);
  // Copies `bytes` of host data into `destination` at this point of the recording. The data is
  // staged in host-visible memory the recorder owns until its next begin(), so the caller may
  // reuse `data` at once: inputs that change from one iteration to the next (ray batches,
  // targets) are recorded this way, and a whole phase of iterations runs as one submission.
  void upload(BufferRange destination, const void* data, VkDeviceSize bytes);
  template <class T>
  void upload(const Buffer& destination, const std::vector<T>& data) {
    upload(destination.range(0, data.size() * sizeof(T)), data.data(), data.size() * sizeof(T));
  }
  // Bytes of host-visible staging the current recording holds.
  VkDeviceSize staged_bytes() const { return staged_bytes_; }
  void fill(BufferRange destination, uint32_t value);
  void update(BufferRange destination, const void* data, uint32_t bytes);
  void timestamp(std::string label);

  // Ends the recording with a barrier that makes its writes visible to later commands and to
  // the host; in slaim's own command buffer it also ends the buffer.
  void end();
  // Submits the ended recording of slaim's own command buffer to the context's queue.
  void submit(const SubmitInfo& info = {});
  // Waits for the submitted recording and reads its timestamps.
  void wait();
  // end(), submit() and wait().
  void submit_and_wait();

  // Queue submissions and host waits for their completion since construction.
  uint64_t submissions() const { return submissions_; }
  uint64_t host_waits() const { return host_waits_; }

  // (label, milliseconds since the first timestamp) from the last submission.
  const std::vector<std::pair<std::string, double>>& timestamps_ms() const { return timings_; }

  // Profiling: from the next begin(), a timestamp follows every command, labelled with its
  // kernel's shader name ("copy", "fill" and "update" for transfers). Labelled timestamps
  // of the caller's own still work alongside.
  void set_profiling(bool enabled);
  bool profiling() const { return profiling_; }
  // Timestamps a profiled recording holds, its begin() included.
  static constexpr uint32_t kProfilingTimestamps = 8192;
  struct KernelTime {
    std::string kernel;
    double ms = 0.0;  // summed over the kernel's dispatches in the submission
    uint32_t dispatches = 0;
  };
  // Per kernel, in order of first dispatch, from the last profiled submission: the time from
  // the previous timestamp to the one after each of its commands.
  std::vector<KernelTime> kernel_profile() const;
  // Profiles summed over every profiled submission waited for, per section: the section is the
  // one set when the submission's recording began (a phase: "tracking", "mapping"). A
  // recording that runs out of timestamps stops timing its later commands; they are counted in
  // its section's untimed_commands.
  struct SectionProfile {
    std::string section;
    uint32_t submissions = 0;
    uint64_t untimed_commands = 0;
    std::vector<KernelTime> kernels;
  };
  // Adds `more` into `totals`, kernel by kernel (kernels new to `totals` go at its end).
  static void add_kernel_times(std::vector<KernelTime>& totals, const std::vector<KernelTime>& more);
  void set_profile_section(std::string section) { profile_section_ = std::move(section); }
  const std::vector<SectionProfile>& section_profiles() const { return section_profiles_; }

  uint64_t ceil_div(uint64_t a, uint64_t b) const { return (a + b - 1) / b; }
  std::pair<uint32_t, uint32_t> fold_groups(uint64_t groups) const;

 private:
  void record_dispatch(const Kernel& kernel, std::initializer_list<BufferRange> bindings, const void* push,
                       uint32_t push_bytes, uint32_t groups_x, uint32_t groups_y, uint32_t groups_z);
  void record_dispatch_indirect(const Kernel& kernel, std::initializer_list<BufferRange> bindings, const void* push,
                                uint32_t push_bytes, BufferRange args);
  void barrier_before_command();
  void profile_after_command(const std::string& label);
  void add_to_section_profile();
  void ensure_query_capacity(uint32_t timestamps);
  void bind(const Kernel& kernel, std::initializer_list<BufferRange> bindings, const void* push,
            uint32_t push_bytes);
  VkDescriptorSet allocate_set(VkDescriptorSetLayout layout);

  void forget_previous_recording();

  enum class State { idle, recording, ended, submitted };

  Context& context_;
  Owned<VkCommandPool> pool_;
  VkCommandBuffer own_commands_ = VK_NULL_HANDLE;  // freed with its pool
  VkCommandBuffer commands_ = VK_NULL_HANDLE;      // the one being recorded: own_commands_ or the application's
  bool application_commands_ = false;
  Owned<VkFence> fence_;
  Owned<VkQueryPool> queries_;
  uint32_t max_timestamps_ = 0;
  std::vector<Owned<VkDescriptorPool>> descriptor_pools_;
  // upload()'s host-visible chunks: the last one is filled, earlier ones are full; all stay
  // alive until the recording has finished.
  std::vector<Buffer> staging_;
  VkDeviceSize staging_used_ = 0, staged_bytes_ = 0;
  size_t current_pool_ = 0;
  State state_ = State::idle;
  bool needs_barrier_ = false;
  bool profiling_ = false;
  uint64_t submissions_ = 0, host_waits_ = 0;
  std::vector<bool> profiled_label_;  // per timestamp: written by profiling, not by the caller
  std::string profile_section_, recording_section_;
  uint64_t untimed_commands_ = 0;  // of the current recording
  bool recording_profiled_ = false;
  std::vector<SectionProfile> section_profiles_;
  std::vector<std::string> timestamp_labels_;
  std::vector<std::pair<std::string, double>> timings_;
};

}  // namespace slaim::gpu
