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
  VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  info.size = bytes;
  info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT |
               VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT | VK_BUFFER_USAGE_STORAGE_TEXEL_BUFFER_BIT |
               VK_BUFFER_USAGE_INDIRECT_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT |
               VK_BUFFER_USAGE_TRANSFER_DST_BIT;
  info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  SLAIM_VK_CHECK(vk.vkCreateBuffer(context.device(), &info, nullptr, &buffer_));

  VkMemoryRequirements requirements{};
  vk.vkGetBufferMemoryRequirements(context.device(), buffer_, &requirements);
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
  VkResult result = vk.vkAllocateMemory(context.device(), &alloc, nullptr, &memory_);
  if (result != VK_SUCCESS) {
    vk.vkDestroyBuffer(context.device(), buffer_, nullptr);
    buffer_ = VK_NULL_HANDLE;
    throw VulkanError(result, "allocating " + std::to_string(requirements.size >> 20) + " MiB for buffer '" + name_ +
                                  "' (" + std::to_string(context.allocated_bytes() >> 20) + " MiB already in use)",
                      std::source_location::current());
  }
  allocation_size_ = requirements.size;
  context.note_allocation(static_cast<int64_t>(allocation_size_));
  SLAIM_VK_CHECK(vk.vkBindBufferMemory(context.device(), buffer_, memory_, 0));
  VkMemoryPropertyFlags flags = context.memory_type_flags(type);
  if (flags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT) {
    SLAIM_VK_CHECK(vk.vkMapMemory(context.device(), memory_, 0, VK_WHOLE_SIZE, 0, &mapped_));
    coherent_ = flags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  }
}

Buffer::~Buffer() { release(); }

void Buffer::release() {
  if (!context_) return;
  const VulkanFunctions& vk = context_->vk();
  for (auto& [key, view] : views_) vk.vkDestroyBufferView(context_->device(), view, nullptr);
  views_.clear();
  if (buffer_) vk.vkDestroyBuffer(context_->device(), buffer_, nullptr);
  if (memory_) {
    vk.vkFreeMemory(context_->device(), memory_, nullptr);
    context_->note_allocation(-static_cast<int64_t>(allocation_size_));
  }
  buffer_ = VK_NULL_HANDLE;
  memory_ = VK_NULL_HANDLE;
  mapped_ = nullptr;
  context_ = nullptr;
}

Buffer::Buffer(Buffer&& other) noexcept { *this = std::move(other); }

Buffer& Buffer::operator=(Buffer&& other) noexcept {
  if (this != &other) {
    release();
    context_ = std::exchange(other.context_, nullptr);
    name_ = std::move(other.name_);
    buffer_ = std::exchange(other.buffer_, VK_NULL_HANDLE);
    memory_ = std::exchange(other.memory_, VK_NULL_HANDLE);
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
    context_->vk().vkCmdCopyBuffer(commands, staging.buffer_, buffer_, 1, &region);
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
    context_->vk().vkCmdCopyBuffer(commands, buffer_, staging.buffer_, 1, &region);
  });
  std::memcpy(data, staging.mapped_, bytes);
}

VkBufferView Buffer::texel_view(VkFormat format, VkDeviceSize offset, VkDeviceSize bytes) const {
  auto key = std::make_tuple(format, offset, bytes);
  auto it = views_.find(key);
  if (it != views_.end()) return it->second;
  VkBufferViewCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO};
  info.buffer = buffer_;
  info.format = format;
  info.offset = offset;
  info.range = bytes;
  VkBufferView view = VK_NULL_HANDLE;
  SLAIM_VK_CHECK(context_->vk().vkCreateBufferView(context_->device(), &info, nullptr, &view));
  views_.emplace(key, view);
  return view;
}

}  // namespace slaim::gpu
