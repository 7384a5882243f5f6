#pragma once
// Sizes that come from user input (image size, rays, samples per ray, hash-table size, grid and
// mesh resolution), checked against what the machine allows before anything is allocated, so
// that a setting too large for the device or the host stops with a message naming the setting
// and the limit instead of a failed allocation, a validation error or a swapping machine.
#include <cstdint>
#include <string>
#include <vector>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/error.hpp"

namespace slaim::gpu {

// A size exceeds a limit of the device or the host; what() names the setting and the limit.
class SizeLimitError : public UnsupportedError {
 public:
  using UnsupportedError::UnsupportedError;
};

// One device buffer a setting sizes.
struct BufferDemand {
  std::string what;            // the buffer and the settings its size comes from
  uint64_t bytes = 0;          // bound whole as a storage buffer (or in ranges of at most this)
  uint64_t texel_elements = 0; // elements of its texel-buffer view; 0: it has none
  uint32_t copies = 1;         // buffers (or sections of one) of this size, for the memory total
};

// Throws SizeLimitError when one buffer exceeds maxStorageBufferRange or maxTexelBufferElements,
// or all of them together exceed the device-local memory.
void check_device_demands(const Capabilities& caps, const std::vector<BufferDemand>& demands);

// The host's physical memory in bytes (0 when it cannot be told).
uint64_t host_memory_bytes();
// Throws SizeLimitError when `bytes` (of what `what` names) exceed `available` bytes, by
// default the host's physical memory.
void check_host_demand(uint64_t bytes, const std::string& what, uint64_t available = host_memory_bytes());

}  // namespace slaim::gpu
