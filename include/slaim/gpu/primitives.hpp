#pragma once
#include <cstdint>

#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/kernel.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/shaders/primitives.h"

namespace slaim::gpu {

class Context;

// Sub-ranges inside scratch buffers start at this alignment, the largest
// minStorageBufferOffsetAlignment that Vulkan allows.
inline constexpr VkDeviceSize kBindingAlignment = 256;
inline VkDeviceSize align_binding(VkDeviceSize bytes) {
  return (bytes + kBindingAlignment - 1) / kBindingAlignment * kBindingAlignment;
}

// The building blocks later kernels record: reduction, scan, float scatter, indirect args.
class Primitives {
 public:
  explicit Primitives(Context& context);

  static constexpr uint32_t kReduceGroupSize = 256;
  static constexpr uint32_t kReduceItemsPerGroup = 4096;
  static constexpr uint32_t kScanGroupSize = 256;
  static constexpr uint32_t kScanBlock = 4 * kScanGroupSize;

  // result (one float) = sum of values[0..count), in an order fixed by count alone.
  static VkDeviceSize reduce_scratch_bytes(uint32_t count);
  void reduce_sum(Recorder& recorder, BufferRange values, uint32_t count, BufferRange result, BufferRange scratch);

  // output[i] = sum of input[0..i) (uint32, wrapping).
  static VkDeviceSize scan_scratch_bytes(uint32_t count);
  void exclusive_scan(Recorder& recorder, BufferRange input, BufferRange output, uint32_t count, BufferRange scratch);

  // accumulators[targets[i]] += values[i] with float atomics, or compare-and-swap where the
  // device lacks them (or the context forces it).
  void scatter_add(Recorder& recorder, BufferRange values, BufferRange targets, BufferRange accumulators,
                   uint32_t count);

  // args (3 uint32) = group counts for counts[count_index] items of items_per_group each.
  void dispatch_args(Recorder& recorder, BufferRange counts, uint32_t count_index, uint32_t items_per_group,
                     BufferRange args);

  // sequence[i] = first + i for i < counts[count_index], dispatched indirectly from args.
  void fill_sequence_indirect(Recorder& recorder, BufferRange counts, uint32_t count_index, uint32_t first,
                              BufferRange sequence, BufferRange args);
  static constexpr uint32_t kSequenceGroupSize = 64;

 private:
  Context& context_;
  KernelRef<shaders::ReduceSumPush> reduce_;
  KernelRef<shaders::ScanPush> scan_blocks_;
  KernelRef<shaders::ScanPush> scan_add_;
  KernelRef<shaders::ScatterAddPush> scatter_add_;
  KernelRef<shaders::DispatchArgsPush> dispatch_args_;
  KernelRef<shaders::FillSequencePush> fill_sequence_;
};

}  // namespace slaim::gpu
