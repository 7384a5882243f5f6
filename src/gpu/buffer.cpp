#include "slaim/gpu/buffer.hpp"

#include <stdexcept>
#include <utility>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/error.hpp"

namespace slaim::gpu {

Buffer::Buffer(Context& context, VkDeviceSize bytes, std::string name, MemoryUsage usage)
    : context_(&context), name_(std::move(name)), size_(bytes) {
  if (bytes == 0) throw std::invalid_argument("buffer '" + name_ + "' must not be empty");
  const VulkanFunctions& vk = context.vk();
  const VkDevice device = context.device();
  VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  info.size = bytes;
  info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT |
               VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT | VK_BUFFER_USAGE_STORAGE_TEXEL_BUFFER_BIT |
               VK_BUFFER_USAGE_INDIRECT_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT |
               VK_BUFFER_USAGE_TRANSFER_DST_BIT;
  info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  VkBuffer buffer = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(vk.vkCreateBuffer(device, &info, nullptr, &buffer));
  buffer_ = {device, buffer, vk.vkDestroyBuffer};

  VkMemoryRequirements requirements{};
  vk.vkGetBufferMemoryRequirements(device, buffer, &requirements);
  VkMemoryPropertyFlags required = 0, preferred = 0;
  switch (usage) {
    case MemoryUsage::Device:
      required = VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT;
      break;
    case MemoryUsage::HostUpload:
      required = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
      break;
    case MemoryUsage::HostReadback:
      required = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
      preferred = VK_MEMORY_PROPERTY_HOST_CACHED_BIT;
      break;
  }
  uint32_t type = context.find_memory_type(requirements.memoryTypeBits, required, preferred);
  VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  alloc.allocationSize = requirements.size;
  alloc.memoryTypeIndex = type;
  VkDeviceMemory memory = VK_NULL_HANDLE;
  VkResult result = vk.vkAllocateMemory(device, &alloc, nullptr, &memory);
  if (result != VK_SUCCESS)
    throw VulkanError(result, "allocating " + std::to_string(requirements.size >> 20) + " MiB for buffer '" + name_ +
                                  "' (" + std::to_string(context.allocated_bytes() >> 20) + " MiB already in use)",
                      SourceLocation::current());
  memory_ = {device, memory, vk.vkFreeMemory};
  SLAIM_VK_CHECK(vk.vkBindBufferMemory(device, buffer, memory, 0));
  VkMemoryPropertyFlags flags = context.memory_type_flags(type);
  if (flags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT) {
    SLAIM_VK_CHECK(vk.vkMapMemory(device, memory, 0, VK_WHOLE_SIZE, 0, &mapped_));
    coherent_ = flags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  }
  allocation_size_ = requirements.size;
  context.note_allocation(static_cast<int64_t>(allocation_size_));
}

Buffer Buffer::adopted(Context& context, VkBuffer buffer, VkDeviceSize bytes, std::string name) {
  if (buffer == VK_NULL_HANDLE) throw std::invalid_argument("buffer '" + name + "' is VK_NULL_HANDLE");
  if (bytes == 0) throw std::invalid_argument("buffer '" + name + "' must not be empty");
  Buffer adopted;
  adopted.context_ = &context;
  adopted.name_ = std::move(name);
  adopted.buffer_ = {context.device(), buffer, nullptr};
  adopted.size_ = bytes;
  return adopted;
}

Buffer::~Buffer() { release(); }

void Buffer::release() {
  if (!context_) return;
  views_.clear();
  buffer_.reset();
  if (memory_) {
    memory_.reset();
    context_->note_allocation(-static_cast<int64_t>(allocation_size_));
  }
  mapped_ = nullptr;
  context_ = nullptr;
}

Buffer::Buffer(Buffer&& other) noexcept { *this = std::move(other); }

Buffer& Buffer::operator=(Buffer&& other) noexcept {
  if (this != &other) {
    release();
    context_ = std::exchange(other.context_, nullptr);
    name_ = std::move(other.name_);
    memory_ = std::move(other.memory_);
    buffer_ = std::move(other.buffer_);
    size_ = std::exchange(other.size_, 0);
    allocation_size_ = std::exchange(other.allocation_size_, 0);
    mapped_ = std::exchange(other.mapped_, nullptr);
    coherent_ = other.coherent_;
    views_ = std::move(other.views_);
    other.views_.clear();
  }
  return *this;
}

BufferRange Buffer::range(VkDeviceSize offset, VkDeviceSize bytes) const {
  if (offset > size_) throw std::out_of_range("range offset past the end of buffer '" + name_ + "'");
  if (bytes == VK_WHOLE_SIZE) bytes = size_ - offset;
  if (offset + bytes > size_) throw std::out_of_range("range past the end of buffer '" + name_ + "'");
  return BufferRange{this, offset, bytes};
}

void Buffer::upload(const void* data, VkDeviceSize bytes, VkDeviceSize offset) {
  if (bytes == 0) return;
  if (offset + bytes > size_)
    throw std::out_of_range("upload of " + std::to_string(bytes) + " bytes past the end of buffer '" + name_ + "'");
  if (mapped_ && coherent_) {
    std::memcpy(static_cast<char*>(mapped_) + offset, data, bytes);
    return;
  }
  Buffer staging(*context_, bytes, name_ + " (staging)", MemoryUsage::HostUpload);
  std::memcpy(staging.mapped_, data, bytes);
  context_->run_now([&](VkCommandBuffer commands) {
    VkBufferCopy region{0, offset, bytes};
    context_->vk().vkCmdCopyBuffer(commands, staging.handle(), handle(), 1, &region);
  });
}

void Buffer::download(void* data, VkDeviceSize bytes, VkDeviceSize offset) const {
  if (bytes == 0) return;
  if (offset + bytes > size_)
    throw std::out_of_range("download of " + std::to_string(bytes) + " bytes past the end of buffer '" + name_ + "'");
  if (mapped_ && coherent_) {
    std::memcpy(data, static_cast<const char*>(mapped_) + offset, bytes);
    return;
  }
  Buffer staging(*context_, bytes, name_ + " (readback)", MemoryUsage::HostReadback);
  context_->run_now([&](VkCommandBuffer commands) {
    VkBufferCopy region{offset, 0, bytes};
    context_->vk().vkCmdCopyBuffer(commands, handle(), staging.handle(), 1, &region);
  });
  std::memcpy(data, staging.mapped_, bytes);
}

VkBufferView Buffer::texel_view(VkFormat format, VkDeviceSize offset, VkDeviceSize bytes) const {
  auto key = std::make_tuple(format, offset, bytes);
  auto it = views_.find(key);
  if (it != views_.end()) return it->second.get();
  VkBufferViewCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO};
  info.buffer = handle();
  info.format = format;
  info.offset = offset;
  info.range = bytes;
  VkBufferView view = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(context_->vk().vkCreateBufferView(context_->device(), &info, nullptr, &view));
  views_.emplace(key, Owned<VkBufferView>(context_->device(), view, context_->vk().vkDestroyBufferView));
  return view;
}

}  // namespace slaim::gpu
