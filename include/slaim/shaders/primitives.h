#ifndef SLAIM_SHADERS_PRIMITIVES_H
#define SLAIM_SHADERS_PRIMITIVES_H
#include "interface.h"

SLAIM_SHADER_NAMESPACE_BEGIN

// reduce_sum.comp: binding 0 input floats, 1 one partial sum per workgroup.
struct ReduceSumPush {
  uint count;
  uint items_per_group;
};
SLAIM_CHECK_PUSH(ReduceSumPush, (count, items_per_group))

// scan_blocks.comp: binding 0 input, 1 output (exclusive scan within each block), 2 block totals.
// scan_add.comp: binding 0 output, 1 scanned block totals.
struct ScanPush {
  uint count;
};
SLAIM_CHECK_PUSH(ScanPush, (count))

// scatter_add_{native,cas}.comp: binding 0 values, 1 target indices, 2 accumulators.
struct ScatterAddPush {
  uint count;
};
SLAIM_CHECK_PUSH(ScatterAddPush, (count))

// dispatch_args.comp: binding 0 the item count (uint at count_index), 1 three uint group counts.
struct DispatchArgsPush {
  uint count_index;
  uint items_per_group;
  uint max_groups_x;
};
SLAIM_CHECK_PUSH(DispatchArgsPush, (count_index, items_per_group, max_groups_x))

// fill_sequence.comp: binding 0 the item count (uint at count_index), 1 output.
struct FillSequencePush {
  uint count_index;
  uint first;
};
SLAIM_CHECK_PUSH(FillSequencePush, (count_index, first))

SLAIM_SHADER_NAMESPACE_END

#endif
