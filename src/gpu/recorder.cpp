#include "slaim/gpu/recorder.hpp"

#include <algorithm>
#include <stdexcept>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/error.hpp"

namespace slaim::gpu {
namespace {
constexpr uint32_t kSetsPerPool = 256;
// The first staging chunk of upload(): a tracking phase's batches fit several times over.
constexpr VkDeviceSize kStagingChunk = 1 << 20;

Owned<VkDescriptorPool> create_descriptor_pool(Context& context) {
  VkDescriptorPoolSize sizes[] = {
      {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, kSetsPerPool * 8},
      {VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, kSetsPerPool * 2},
      {VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, kSetsPerPool * 2},
      {VK_DESCRIPTOR_TYPE_STORAGE_TEXEL_BUFFER, kSetsPerPool * 2},
  };
  VkDescriptorPoolCreateInfo info{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  info.maxSets = kSetsPerPool;
  info.poolSizeCount = 4;
  info.pPoolSizes = sizes;
  VkDescriptorPool pool = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(context.vk().vkCreateDescriptorPool(context.device(), &info, nullptr, &pool));
  return {context.device(), pool, context.vk().vkDestroyDescriptorPool};
}
}  // namespace

Recorder::Recorder(Context& context, uint32_t max_timestamps) : context_(context), max_timestamps_(max_timestamps) {
  const VulkanFunctions& vk = context.vk();
  const VkDevice device = context.device();
  VkCommandPoolCreateInfo pool_info{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  pool_info.queueFamilyIndex = context.queue_family();
  VkCommandPool pool = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(vk.vkCreateCommandPool(device, &pool_info, nullptr, &pool));
  pool_ = {device, pool, vk.vkDestroyCommandPool};
  VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  alloc.commandPool = pool;
  alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  alloc.commandBufferCount = 1;
  SLAIM_VK_CHECK(vk.vkAllocateCommandBuffers(device, &alloc, &own_commands_));
  VkFenceCreateInfo fence_info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  VkFence fence = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(vk.vkCreateFence(device, &fence_info, nullptr, &fence));
  fence_ = {device, fence, vk.vkDestroyFence};
  max_timestamps_ = 0;
  ensure_query_capacity(max_timestamps);
  descriptor_pools_.push_back(create_descriptor_pool(context));
}

void Recorder::ensure_query_capacity(uint32_t timestamps) {
  if (!context_.caps().timestamps || timestamps <= max_timestamps_) return;
  if (state_ == State::recording) throw std::logic_error("the timestamp capacity changes only between recordings");
  VkQueryPoolCreateInfo query_info{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
  query_info.queryType = VK_QUERY_TYPE_TIMESTAMP;
  query_info.queryCount = timestamps;
  VkQueryPool queries = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(context_.vk().vkCreateQueryPool(context_.device(), &query_info, nullptr, &queries));
  queries_ = {context_.device(), queries, context_.vk().vkDestroyQueryPool};
  max_timestamps_ = timestamps;
}

void Recorder::set_profiling(bool enabled) {
  if (enabled) ensure_query_capacity(kProfilingTimestamps);
  profiling_ = enabled;
}

Recorder::~Recorder() {
  const VulkanFunctions& vk = context_.vk();
  // The command pool, fence and descriptor pools go with the recorder: its own submission
  // must have finished (an application's is the application's to wait for).
  if (state_ == State::submitted) vk.vkWaitForFences(context_.device(), 1, fence_.address(), VK_TRUE, UINT64_MAX);
  if (state_ == State::recording && !application_commands_) vk.vkEndCommandBuffer(own_commands_);
}

void Recorder::forget_previous_recording() {
  for (const auto& pool : descriptor_pools_)
    SLAIM_VK_CHECK(context_.vk().vkResetDescriptorPool(context_.device(), pool.get(), 0));
  current_pool_ = 0;
  // Keep the largest chunk: the next recording of the same phase needs as much again.
  if (staging_.size() > 1) staging_.erase(staging_.begin(), staging_.end() - 1);
  staging_used_ = staged_bytes_ = 0;
  timestamp_labels_.clear();
  profiled_label_.clear();
  timings_.clear();
  untimed_commands_ = 0;
  recording_section_ = profile_section_;
  recording_profiled_ = profiling_;
}

void Recorder::begin() {
  const VulkanFunctions& vk = context_.vk();
  if (state_ == State::submitted) wait();
  if (state_ == State::recording && !application_commands_) SLAIM_VK_CHECK(vk.vkEndCommandBuffer(own_commands_));
  SLAIM_VK_CHECK(vk.vkResetCommandPool(context_.device(), pool_.get(), 0));
  forget_previous_recording();
  commands_ = own_commands_;
  application_commands_ = false;
  VkCommandBufferBeginInfo begin_info{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  begin_info.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  SLAIM_VK_CHECK(vk.vkBeginCommandBuffer(commands_, &begin_info));
  if (queries_) vk.vkCmdResetQueryPool(commands_, queries_.get(), 0, max_timestamps_);
  state_ = State::recording;
  needs_barrier_ = false;
  if (profiling_) profile_after_command("begin");
}

void Recorder::profile_after_command(const std::string& label) {
  if (!profiling_) return;
  if (queries_ && !application_commands_ && timestamp_labels_.size() >= max_timestamps_) {
    ++untimed_commands_;
    return;
  }
  const size_t before = timestamp_labels_.size();
  timestamp(label);
  if (timestamp_labels_.size() > before) profiled_label_.back() = true;
}

std::vector<Recorder::KernelTime> Recorder::kernel_profile() const {
  std::vector<KernelTime> kernels;
  for (size_t i = 1; i < timings_.size(); ++i) {
    if (!profiled_label_[i]) continue;
    auto it = std::find_if(kernels.begin(), kernels.end(), [&](const KernelTime& k) { return k.kernel == timings_[i].first; });
    if (it == kernels.end()) it = kernels.insert(kernels.end(), KernelTime{timings_[i].first});
    it->ms += timings_[i].second - timings_[i - 1].second;
    ++it->dispatches;
  }
  return kernels;
}

void Recorder::begin(VkCommandBuffer commands) {
  if (!commands) throw std::invalid_argument("Recorder::begin(commands) needs the application's command buffer");
  if (state_ == State::submitted) wait();
  if (state_ == State::recording && !application_commands_)
    SLAIM_VK_CHECK(context_.vk().vkEndCommandBuffer(own_commands_));
  forget_previous_recording();
  commands_ = commands;
  application_commands_ = true;
  state_ = State::recording;
  // The application's commands before may have written what slaim reads (from compute and
  // transfer; writes of other stages need the application's own barrier).
  needs_barrier_ = true;
}

std::pair<uint32_t, uint32_t> Recorder::fold_groups(uint64_t groups) const {
  const auto& limit = context_.caps().max_workgroup_count;
  uint64_t max_x = std::min<uint64_t>(limit[0], 65535);
  if (groups <= max_x) return {static_cast<uint32_t>(std::max<uint64_t>(groups, 1)), 1};
  uint64_t y = ceil_div(groups, max_x);
  if (y > limit[1]) throw std::length_error("dispatch of " + std::to_string(groups) + " workgroups exceeds the device's grid");
  return {static_cast<uint32_t>(max_x), static_cast<uint32_t>(y)};
}

void Recorder::barrier_before_command() {
  if (state_ != State::recording) throw std::logic_error("Recorder used before begin()");
  if (!needs_barrier_) {
    needs_barrier_ = true;
    return;
  }
  VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  barrier.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  barrier.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_UNIFORM_READ_BIT |
                          VK_ACCESS_INDIRECT_COMMAND_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                          VK_ACCESS_TRANSFER_WRITE_BIT;
  context_.vk().vkCmdPipelineBarrier(
      commands_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
      VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_DRAW_INDIRECT_BIT, 0, 1,
      &barrier, 0, nullptr, 0, nullptr);
}

VkDescriptorSet Recorder::allocate_set(VkDescriptorSetLayout layout) {
  const VulkanFunctions& vk = context_.vk();
  while (true) {
    VkDescriptorSetAllocateInfo info{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    info.descriptorPool = descriptor_pools_[current_pool_].get();
    info.descriptorSetCount = 1;
    info.pSetLayouts = &layout;
    VkDescriptorSet set = VK_NULL_HANDLE;
    VkResult result = vk.vkAllocateDescriptorSets(context_.device(), &info, &set);
    if (result == VK_SUCCESS) return set;
    if (result != VK_ERROR_OUT_OF_POOL_MEMORY && result != VK_ERROR_FRAGMENTED_POOL) SLAIM_VK_CHECK(result);
    if (++current_pool_ == descriptor_pools_.size()) descriptor_pools_.push_back(create_descriptor_pool(context_));
  }
}

void Recorder::bind(const Kernel& kernel, std::initializer_list<BufferRange> bindings, const void* push,
                    uint32_t push_bytes) {
  const KernelDesc& desc = kernel.desc();
  const ShaderInterface& shader = kernel.shader_interface();
  if (bindings.size() != shader.bindings.size())
    throw std::invalid_argument("kernel '" + desc.shader + "' takes " + std::to_string(shader.bindings.size()) +
                                " buffers, got " + std::to_string(bindings.size()));
  if (push_bytes != shader.push_constant_bytes)
    throw std::invalid_argument("kernel '" + desc.shader + "' takes " + std::to_string(shader.push_constant_bytes) +
                                " bytes of push constants, got " + std::to_string(push_bytes));
  const Capabilities& caps = context_.caps();
  VkDescriptorSet set = allocate_set(kernel.set_layout());
  std::vector<VkDescriptorBufferInfo> buffer_infos(bindings.size());
  std::vector<VkBufferView> views(bindings.size());
  std::vector<VkWriteDescriptorSet> writes(bindings.size());
  uint32_t i = 0;
  for (const BufferRange& range : bindings) {
    if (!range.buffer || !range.buffer->handle())
      throw std::invalid_argument("kernel '" + desc.shader + "' binding " + std::to_string(i) + " has no buffer");
    VkWriteDescriptorSet& write = writes[i];
    write = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    write.dstSet = set;
    write.dstBinding = i;
    write.descriptorCount = 1;
    BindingType type = shader.bindings[i];
    auto too_large = [&](uint64_t limit, const char* what) {
      throw UnsupportedError("buffer '" + range.buffer->name() + "' binds " + std::to_string(range.size) +
                             " bytes as " + what + " in kernel '" + desc.shader + "'; the device allows " +
                             std::to_string(limit));
    };
    if (type == BindingType::Storage || type == BindingType::Uniform) {
      bool storage = type == BindingType::Storage;
      uint64_t limit = storage ? caps.max_storage_buffer_range : caps.max_uniform_buffer_range;
      if (range.size > limit) too_large(limit, storage ? "a storage buffer" : "a uniform buffer");
      buffer_infos[i] = {range.buffer->handle(), range.offset, range.size};
      write.descriptorType = storage ? VK_DESCRIPTOR_TYPE_STORAGE_BUFFER : VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER;
      write.pBufferInfo = &buffer_infos[i];
    } else {
      if (range.texel_format == VK_FORMAT_UNDEFINED)
        throw std::invalid_argument("kernel '" + desc.shader + "' binding " + std::to_string(i) +
                                    " is a texel buffer; pass range.as_texels(format)");
      views[i] = range.buffer->texel_view(range.texel_format, range.offset, range.size);
      write.descriptorType = type == BindingType::UniformTexel ? VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER
                                                               : VK_DESCRIPTOR_TYPE_STORAGE_TEXEL_BUFFER;
      write.pTexelBufferView = &views[i];
    }
    ++i;
  }
  const VulkanFunctions& vk = context_.vk();
  vk.vkUpdateDescriptorSets(context_.device(), static_cast<uint32_t>(writes.size()), writes.data(), 0, nullptr);
  vk.vkCmdBindPipeline(commands_, VK_PIPELINE_BIND_POINT_COMPUTE, kernel.pipeline());
  vk.vkCmdBindDescriptorSets(commands_, VK_PIPELINE_BIND_POINT_COMPUTE, kernel.layout(), 0, 1, &set, 0, nullptr);
  if (push_bytes) vk.vkCmdPushConstants(commands_, kernel.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes, push);
}

void Recorder::record_dispatch(const Kernel& kernel, std::initializer_list<BufferRange> bindings, const void* push,
                               uint32_t push_bytes, uint32_t groups_x, uint32_t groups_y, uint32_t groups_z) {
  barrier_before_command();
  bind(kernel, bindings, push, push_bytes);
  const auto& limit = context_.caps().max_workgroup_count;
  if (groups_x > limit[0] || groups_y > limit[1] || groups_z > limit[2])
    throw std::length_error("dispatch of kernel '" + kernel.desc().shader + "' exceeds the device's workgroup count");
  context_.vk().vkCmdDispatch(commands_, groups_x, groups_y, groups_z);
  profile_after_command(kernel.desc().shader);
}

void Recorder::record_dispatch_indirect(const Kernel& kernel, std::initializer_list<BufferRange> bindings,
                                        const void* push, uint32_t push_bytes, BufferRange args) {
  barrier_before_command();
  bind(kernel, bindings, push, push_bytes);
  if (args.size < 3 * sizeof(uint32_t)) throw std::invalid_argument("indirect dispatch arguments need 12 bytes");
  context_.vk().vkCmdDispatchIndirect(commands_, args.buffer->handle(), args.offset);
  profile_after_command(kernel.desc().shader);
}

void Recorder::copy(BufferRange source, BufferRange destination) {
  barrier_before_command();
  if (destination.size < source.size)
    throw std::invalid_argument("copy from '" + source.buffer->name() + "' does not fit '" + destination.buffer->name() + "'");
  VkBufferCopy region{source.offset, destination.offset, source.size};
  context_.vk().vkCmdCopyBuffer(commands_, source.buffer->handle(), destination.buffer->handle(), 1, &region);
  profile_after_command("copy");
}

void Recorder::upload(BufferRange destination, const void* data, VkDeviceSize bytes) {
  if (bytes == 0) return;
  if (bytes > destination.size)
    throw std::invalid_argument("upload of " + std::to_string(bytes) + " bytes does not fit '" +
                                destination.buffer->name() + "'");
  const VkDeviceSize offset = (staging_used_ + 15) & ~VkDeviceSize(15);
  if (staging_.empty() || offset + bytes > staging_.back().size()) {
    const VkDeviceSize previous = staging_.empty() ? 0 : staging_.back().size();
    staging_.emplace_back(context_, std::max({kStagingChunk, 2 * previous, bytes}), "recorder staging",
                          MemoryUsage::HostUpload);
    staging_used_ = 0;
  }
  Buffer& chunk = staging_.back();
  const VkDeviceSize at = (staging_used_ + 15) & ~VkDeviceSize(15);
  chunk.upload(data, bytes, at);
  staging_used_ = at + bytes;
  staged_bytes_ += bytes;
  copy(chunk.range(at, bytes), destination);
}

void Recorder::fill(BufferRange destination, uint32_t value) {
  barrier_before_command();
  context_.vk().vkCmdFillBuffer(commands_, destination.buffer->handle(), destination.offset, destination.size & ~VkDeviceSize(3),
                                value);
  profile_after_command("fill");
}

void Recorder::update(BufferRange destination, const void* data, uint32_t bytes) {
  barrier_before_command();
  if (bytes > 65536 || bytes % 4 != 0) throw std::invalid_argument("update takes at most 65536 bytes, a multiple of 4");
  context_.vk().vkCmdUpdateBuffer(commands_, destination.buffer->handle(), destination.offset, bytes, data);
  profile_after_command("update");
}

void Recorder::timestamp(std::string label) {
  // An application's command buffer gives no point at which the results could be read.
  if (!queries_ || application_commands_) return;
  if (timestamp_labels_.size() >= max_timestamps_) throw std::length_error("too many timestamps in one recording");
  context_.vk().vkCmdWriteTimestamp(commands_, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queries_.get(),
                                    static_cast<uint32_t>(timestamp_labels_.size()));
  timestamp_labels_.push_back(std::move(label));
  profiled_label_.push_back(false);
}

void Recorder::end() {
  if (state_ != State::recording) throw std::logic_error("Recorder::end() without begin()");
  const VulkanFunctions& vk = context_.vk();
  VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  barrier.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  barrier.dstAccessMask = VK_ACCESS_MEMORY_READ_BIT | VK_ACCESS_MEMORY_WRITE_BIT | VK_ACCESS_HOST_READ_BIT;
  vk.vkCmdPipelineBarrier(commands_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                          VK_PIPELINE_STAGE_ALL_COMMANDS_BIT | VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &barrier, 0, nullptr,
                          0, nullptr);
  if (application_commands_) {
    commands_ = VK_NULL_HANDLE;
    state_ = State::idle;
    return;
  }
  SLAIM_VK_CHECK(vk.vkEndCommandBuffer(commands_));
  state_ = State::ended;
}

void Recorder::submit(const SubmitInfo& info) {
  if (state_ != State::ended)
    throw std::logic_error(state_ == State::recording ? "Recorder::submit() before end()"
                           : application_commands_   ? "Recorder::submit() of a recording into the application's "
                                                       "command buffer: the application submits it"
                                                     : "Recorder::submit() without a new recording");
  const VulkanFunctions& vk = context_.vk();
  std::vector<VkSemaphore> wait_semaphores;
  std::vector<VkPipelineStageFlags> wait_stages;
  for (const SemaphoreWait& wait : info.wait) {
    if (!wait.semaphore) throw std::invalid_argument("Recorder::submit(): a wait without a semaphore");
    wait_semaphores.push_back(wait.semaphore);
    wait_stages.push_back(wait.stages);
  }
  VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  submit.waitSemaphoreCount = static_cast<uint32_t>(wait_semaphores.size());
  submit.pWaitSemaphores = wait_semaphores.data();
  submit.pWaitDstStageMask = wait_stages.data();
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &own_commands_;
  submit.signalSemaphoreCount = static_cast<uint32_t>(info.signal.size());
  submit.pSignalSemaphores = info.signal.data();
  SLAIM_VK_CHECK(vk.vkResetFences(context_.device(), 1, fence_.address()));
  {
    Context::QueueGuard guard = context_.lock_queue();
    SLAIM_VK_CHECK(vk.vkQueueSubmit(context_.queue(), 1, &submit, info.fence ? info.fence : fence_.get()));
    // A fence submitted without work signals once everything submitted before it has finished.
    if (info.fence) SLAIM_VK_CHECK(vk.vkQueueSubmit(context_.queue(), 0, nullptr, fence_.get()));
  }
  ++submissions_;
  state_ = State::submitted;
}

void Recorder::submit_and_wait() {
  if (state_ != State::recording) throw std::logic_error("submit_and_wait() without begin()");
  if (application_commands_)
    throw std::logic_error("submit_and_wait() on a recording into the application's command buffer: the application submits it");
  end();
  submit();
  wait();
}

void Recorder::wait() {
  if (state_ != State::submitted) throw std::logic_error("Recorder::wait() without submit()");
  const VulkanFunctions& vk = context_.vk();
  SLAIM_VK_CHECK(vk.vkWaitForFences(context_.device(), 1, fence_.address(), VK_TRUE, UINT64_MAX));
  ++host_waits_;
  state_ = State::idle;
  timings_.clear();
  if (queries_ && !timestamp_labels_.empty()) {
    std::vector<uint64_t> ticks(timestamp_labels_.size());
    SLAIM_VK_CHECK(vk.vkGetQueryPoolResults(context_.device(), queries_.get(), 0, static_cast<uint32_t>(ticks.size()),
                                            ticks.size() * sizeof(uint64_t), ticks.data(), sizeof(uint64_t),
                                            VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT));
    double period_ms = context_.caps().timestamp_period_ns * 1e-6;
    for (size_t i = 0; i < ticks.size(); ++i)
      timings_.emplace_back(timestamp_labels_[i], static_cast<double>(ticks[i] - ticks[0]) * period_ms);
  }
  if (recording_profiled_) add_to_section_profile();
}

void Recorder::add_to_section_profile() {
  auto section = std::find_if(section_profiles_.begin(), section_profiles_.end(),
                              [&](const SectionProfile& s) { return s.section == recording_section_; });
  if (section == section_profiles_.end())
    section = section_profiles_.insert(section_profiles_.end(), SectionProfile{recording_section_});
  ++section->submissions;
  section->untimed_commands += untimed_commands_;
  add_kernel_times(section->kernels, kernel_profile());
}

void Recorder::add_kernel_times(std::vector<KernelTime>& totals, const std::vector<KernelTime>& more) {
  for (const KernelTime& k : more) {
    auto total = std::find_if(totals.begin(), totals.end(), [&](const KernelTime& t) { return t.kernel == k.kernel; });
    if (total == totals.end()) total = totals.insert(totals.end(), KernelTime{k.kernel});
    total->ms += k.ms;
    total->dispatches += k.dispatches;
  }
}

}  // namespace slaim::gpu
