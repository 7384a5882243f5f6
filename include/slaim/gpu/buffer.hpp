#pragma once
#include <cstdint>
#include <cstring>
#include <map>
#include <span>
#include <string>
#include <tuple>
#include <vector>

#include "slaim/gpu/handle.hpp"
#include "slaim/gpu/vulkan_api.hpp"

namespace slaim::gpu {

class Context;
class Buffer;

// A byte range of a buffer, as bound to a kernel or used by a copy.
struct BufferRange {
  const Buffer* buffer = nullptr;
  VkDeviceSize offset = 0;
  VkDeviceSize size = 0;
  // Only for texel-buffer bindings: the element format the view reads.
  VkFormat texel_format = VK_FORMAT_UNDEFINED;

  BufferRange as_texels(VkFormat format) const {
    BufferRange r = *this;
    r.texel_format = format;
    return r;
  }
};

enum class MemoryUsage {
  Device,     // fast for kernels; mapped too where the device allows (CPU drivers, ReBAR)
  HostUpload, // host-visible staging for uploads
  HostReadback // host-visible, cached where possible, for downloads
};

// A move-only device buffer usable as storage, uniform, texel, indirect and copy operand.
class Buffer {
 public:
  Buffer() = default;
  Buffer(Context& context, VkDeviceSize bytes, std::string name, MemoryUsage usage = MemoryUsage::Device);
  // An application's buffer on the context's device, `bytes` long, bound by slaim's kernels but
  // never destroyed or mapped by it (transfers go through staging). Its usage must include
  // VK_BUFFER_USAGE_STORAGE_BUFFER_BIT.
  static Buffer adopted(Context& context, VkBuffer buffer, VkDeviceSize bytes, std::string name);
  ~Buffer();
  Buffer(Buffer&& other) noexcept;
  Buffer& operator=(Buffer&& other) noexcept;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  VkBuffer handle() const { return buffer_.get(); }
  VkDeviceSize size() const { return size_; }
  const std::string& name() const { return name_; }
  bool mapped() const { return mapped_ != nullptr; }
  explicit operator bool() const { return static_cast<bool>(buffer_); }

  BufferRange range(VkDeviceSize offset = 0, VkDeviceSize bytes = VK_WHOLE_SIZE) const;
  template <class T>
  BufferRange elements(VkDeviceSize first, VkDeviceSize count) const {
    return range(first * sizeof(T), count * sizeof(T));
  }
  operator BufferRange() const { return range(); }

  // Synchronous transfers (direct through the mapping where there is one, else staging).
  void upload(const void* data, VkDeviceSize bytes, VkDeviceSize offset = 0);
  void download(void* data, VkDeviceSize bytes, VkDeviceSize offset = 0) const;
  template <class T>
  void upload(std::span<const T> data, VkDeviceSize first = 0) {
    upload(data.data(), data.size_bytes(), first * sizeof(T));
  }
  template <class T>
  void upload(const std::vector<T>& data, VkDeviceSize first = 0) {
    upload(std::span<const T>(data), first);
  }
  template <class T>
  std::vector<T> download(VkDeviceSize first = 0, VkDeviceSize count = VK_WHOLE_SIZE) const {
    if (count == VK_WHOLE_SIZE) count = size_ / sizeof(T) - first;
    std::vector<T> out(count);
    download(out.data(), count * sizeof(T), first * sizeof(T));
    return out;
  }

  // The cached view for a texel-buffer binding of a sub-range.
  VkBufferView texel_view(VkFormat format, VkDeviceSize offset, VkDeviceSize bytes) const;

 private:
  void release();

  // Destroyed in reverse order: views, buffer, memory.
  Context* context_ = nullptr;
  std::string name_;
  Owned<VkDeviceMemory> memory_;
  Owned<VkBuffer> buffer_;
  VkDeviceSize size_ = 0;
  VkDeviceSize allocation_size_ = 0;  // counted in the context's accounting once the buffer is complete
  void* mapped_ = nullptr;
  bool coherent_ = true;
  mutable std::map<std::tuple<VkFormat, VkDeviceSize, VkDeviceSize>, Owned<VkBufferView>> views_;
};

}  // namespace slaim::gpu
