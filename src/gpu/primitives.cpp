#include "slaim/gpu/primitives.hpp"

#include <stdexcept>
#include <vector>

#include "slaim/gpu/context.hpp"
#include "slaim/shaders/primitives.h"

namespace slaim::gpu {
namespace {

uint32_t ceil_div(uint32_t a, uint32_t b) { return (a + b - 1) / b; }

std::vector<uint32_t> reduce_pass_sizes(uint32_t count) {
  std::vector<uint32_t> sizes;  // partial sums written by each pass but the last
  for (uint32_t n = ceil_div(count, Primitives::kReduceItemsPerGroup); n > 1;
       n = ceil_div(n, Primitives::kReduceItemsPerGroup))
    sizes.push_back(n);
  return sizes;
}

std::vector<uint32_t> scan_level_sizes(uint32_t count) {
  std::vector<uint32_t> sizes;  // block totals of each level that has more than one block
  for (uint32_t n = count; n > Primitives::kScanBlock; n = ceil_div(n, Primitives::kScanBlock))
    sizes.push_back(ceil_div(n, Primitives::kScanBlock));
  return sizes;
}

void require_fit(const BufferRange& range, VkDeviceSize bytes, const char* what) {
  if (range.size < bytes)
    throw std::invalid_argument(std::string(what) + " range of buffer '" + range.buffer->name() + "' holds " +
                                std::to_string(range.size) + " bytes; " + std::to_string(bytes) + " needed");
}

}  // namespace

Primitives::Primitives(Context& context)
    : context_(context),
      reduce_(context.kernel<shaders::ReduceSumPush>({"reduce_sum", kReduceGroupSize})),
      scan_blocks_(context.kernel<shaders::ScanPush>({"scan_blocks", kScanGroupSize})),
      scan_add_(context.kernel<shaders::ScanPush>({"scan_add", kScanGroupSize})),
      scatter_add_(context.kernel<shaders::ScatterAddPush>({context.atomic_variant("scatter_add"), 64})),
      dispatch_args_(context.kernel<shaders::DispatchArgsPush>({"dispatch_args", 1})),
      fill_sequence_(context.kernel<shaders::FillSequencePush>({"fill_sequence", kSequenceGroupSize})) {}

VkDeviceSize Primitives::reduce_scratch_bytes(uint32_t count) {
  VkDeviceSize bytes = kBindingAlignment;
  for (uint32_t n : reduce_pass_sizes(count)) bytes += align_binding(n * sizeof(float));
  return bytes;
}

void Primitives::reduce_sum(Recorder& recorder, BufferRange values, uint32_t count, BufferRange result,
                            BufferRange scratch) {
  require_fit(values, VkDeviceSize(count) * sizeof(float), "reduce input");
  require_fit(result, sizeof(float), "reduce result");
  require_fit(scratch, reduce_scratch_bytes(count), "reduce scratch");
  BufferRange input = values;
  uint32_t n = count;
  VkDeviceSize offset = 0;
  for (uint32_t partials : reduce_pass_sizes(count)) {
    BufferRange output = scratch.buffer->range(scratch.offset + offset, partials * sizeof(float));
    shaders::ReduceSumPush push{n, kReduceItemsPerGroup};
    auto [x, y] = recorder.fold_groups(partials);
    recorder.dispatch(reduce_, {input, output}, push, x, y);
    offset += align_binding(partials * sizeof(float));
    input = output;
    n = partials;
  }
  shaders::ReduceSumPush push{n, kReduceItemsPerGroup};
  recorder.dispatch(reduce_, {input, result.buffer->range(result.offset, sizeof(float))}, push, 1);
}

VkDeviceSize Primitives::scan_scratch_bytes(uint32_t count) {
  VkDeviceSize bytes = 2 * kBindingAlignment;  // the single total of the top level
  for (uint32_t n : scan_level_sizes(count)) bytes += 2 * align_binding(n * sizeof(uint32_t));
  return bytes;
}

void Primitives::exclusive_scan(Recorder& recorder, BufferRange input, BufferRange output, uint32_t count,
                                BufferRange scratch) {
  require_fit(input, VkDeviceSize(count) * sizeof(uint32_t), "scan input");
  require_fit(output, VkDeviceSize(count) * sizeof(uint32_t), "scan output");
  require_fit(scratch, scan_scratch_bytes(count), "scan scratch");
  // Down: scan each level's blocks, the block totals becoming the next level's input.
  struct Level {
    BufferRange in, out, totals;
    uint32_t count;
  };
  std::vector<Level> levels;
  VkDeviceSize offset = 0;
  auto take = [&](uint32_t n) {
    BufferRange r = scratch.buffer->range(scratch.offset + offset, std::max<uint32_t>(n, 1) * sizeof(uint32_t));
    offset += align_binding(std::max<uint32_t>(n, 1) * sizeof(uint32_t));
    return r;
  };
  BufferRange in = input, out = output;
  uint32_t n = count;
  for (uint32_t totals_count : scan_level_sizes(count)) {
    BufferRange totals = take(totals_count);
    levels.push_back({in, out, totals, n});
    in = totals;
    out = take(totals_count);
    n = totals_count;
  }
  BufferRange top_total = take(1);
  levels.push_back({in, out, top_total, n});
  for (const Level& level : levels) {
    shaders::ScanPush push{level.count};
    auto [x, y] = recorder.fold_groups(ceil_div(level.count, kScanBlock));
    recorder.dispatch(scan_blocks_, {level.in, level.out, level.totals}, push, x, y);
  }
  // Up: offset each level's blocks by the scanned totals from the level above.
  for (size_t i = levels.size() - 1; i-- > 0;) {
    shaders::ScanPush push{levels[i].count};
    auto [x, y] = recorder.fold_groups(ceil_div(levels[i].count, kScanBlock));
    recorder.dispatch(scan_add_, {levels[i].out, levels[i + 1].out}, push, x, y);
  }
}

void Primitives::scatter_add(Recorder& recorder, BufferRange values, BufferRange targets, BufferRange accumulators,
                             uint32_t count) {
  require_fit(values, VkDeviceSize(count) * sizeof(float), "scatter values");
  require_fit(targets, VkDeviceSize(count) * sizeof(uint32_t), "scatter targets");
  recorder.dispatch_items(scatter_add_, {values, targets, accumulators}, shaders::ScatterAddPush{count}, count);
}

void Primitives::dispatch_args(Recorder& recorder, BufferRange counts, uint32_t count_index, uint32_t items_per_group,
                               BufferRange args) {
  require_fit(args, 3 * sizeof(uint32_t), "indirect arguments");
  uint32_t max_x = std::min<uint32_t>(context_.caps().max_workgroup_count[0], 65535);
  recorder.dispatch(dispatch_args_, {counts, args.buffer->range(args.offset, 3 * sizeof(uint32_t))},
                    shaders::DispatchArgsPush{count_index, items_per_group, max_x}, 1);
}

void Primitives::fill_sequence_indirect(Recorder& recorder, BufferRange counts, uint32_t count_index, uint32_t first,
                                        BufferRange sequence, BufferRange args) {
  recorder.dispatch_indirect(fill_sequence_, {counts, sequence}, shaders::FillSequencePush{count_index, first}, args);
}

}  // namespace slaim::gpu
