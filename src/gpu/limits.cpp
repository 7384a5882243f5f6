#include "slaim/gpu/limits.hpp"

#include <unistd.h>

#include <cstdio>

namespace slaim::gpu {

namespace {

std::string bytes_text(uint64_t bytes) {
  char text[64];
  if (bytes >= (1ull << 30))
    std::snprintf(text, sizeof(text), "%.1f GiB", double(bytes) / double(1ull << 30));
  else
    std::snprintf(text, sizeof(text), "%.1f MiB", double(bytes) / double(1ull << 20));
  return text;
}

}  // namespace

void check_device_demands(const Capabilities& caps, const std::vector<BufferDemand>& demands) {
  uint64_t total = 0;
  for (const BufferDemand& d : demands) {
    if (d.bytes > caps.max_storage_buffer_range)
      throw SizeLimitError(d.what + " needs a buffer of " + bytes_text(d.bytes) + ", more than the device's " +
                           "maxStorageBufferRange (" + bytes_text(caps.max_storage_buffer_range) + " on " +
                           caps.device_name + "): lower it");
    if (d.texel_elements > caps.max_texel_buffer_elements)
      throw SizeLimitError(d.what + " needs a texel buffer of " + std::to_string(d.texel_elements) +
                           " elements, more than the device's maxTexelBufferElements (" +
                           std::to_string(caps.max_texel_buffer_elements) + " on " + caps.device_name + "): lower it");
    total += d.bytes * d.copies;
  }
  if (caps.device_local_bytes && total > caps.device_local_bytes) {
    std::string names;
    for (const BufferDemand& d : demands) names += (names.empty() ? "" : ", ") + d.what + " " + bytes_text(d.bytes * d.copies);
    throw SizeLimitError("the device buffers need " + bytes_text(total) + " together, more than the device-local memory (" +
                         bytes_text(caps.device_local_bytes) + " on " + caps.device_name + "): " + names +
                         "; lower the largest");
  }
}

uint64_t host_memory_bytes() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
  return pages > 0 && page > 0 ? uint64_t(pages) * uint64_t(page) : 0;
}

void check_host_demand(uint64_t bytes, const std::string& what, uint64_t available) {
  if (available && bytes > available)
    throw SizeLimitError(what + " needs " + bytes_text(bytes) + " of host memory, more than this machine's " +
                         bytes_text(available));
}

}  // namespace slaim::gpu
