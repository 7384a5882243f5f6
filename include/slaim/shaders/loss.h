// Push constants and codes of the loss kernels (depth_reduce.comp, patch_loss.comp) and of the
// KL term that composite_backward.comp adds per ray.
#ifndef SLAIM_SHADERS_LOSS_H
#define SLAIM_SHADERS_LOSS_H
#include "interface.h"

// CompositeBackwardPush::target: the ray-termination distribution the KL term pulls towards
// (loss::TerminationTarget on the host, mapped by loss::kl_target_code).
#define SLAIM_KL_TARGET_NONE 0u
#define SLAIM_KL_TARGET_SECH2 1u
#define SLAIM_KL_TARGET_GAUSSIAN 2u

SLAIM_SHADER_NAMESPACE_BEGIN

// depth_reduce.comp: one Gaussian-pyramid level of rendered depth by the median rule over
// the valid cells of each 5x5 window, stride 2. 0 input cells, 1 output cells (both depth cells,
// patch-major, side_in^2 and side_out^2 per patch).
struct DepthReducePush {
  uint patch_count;
  uint side_in;
  uint side_out;
};
SLAIM_CHECK_PUSH(DepthReducePush, (patch_count, side_in, side_out))

// PatchPush::depth_reduce (loss::DepthReduce on the host).
#define SLAIM_DEPTH_REDUCE_MEDIAN 0u
#define SLAIM_DEPTH_REDUCE_GAUSSIAN 1u

// patch_loss.comp: 0 patch targets (vec4 rgb, depth), 1 reduce weights (side^2, patch-local
// row-major), 2 per-ray colour, 3 depth cells: median, the reduced ones (one per patch);
// gaussian, the patch-major level-0 ones (side^2 per patch), 4 per-patch colour loss, 5
// per-patch depth loss, 6 per-patch reduced colour (vec4: rgb, then for gaussian the depth
// residual's sign over the patch's valid weight), 7 batch counts.
// patch_backward.comp: 0 patch targets, 1 reduce weights, 2 reduced colour, 3 depth cells as
// for patch_loss, 4 per-ray grad colour (vec4), 5 per-ray grad depth, 6 batch counts.
// Depth cells: vec4 depth, ray index bits, measured depth (0: invalid), samples.
// Batch counts: uint patches with a valid target depth, uint patch-major positions with a
// valid measured depth (the normalisers of the depth and the KL term).
struct PatchPush {
  uint patch_count;
  uint side;          // receptive field side at level 0
  float rgb_scale;    // 1 / patches
  float depth_weight;  // lambda_d times the schedule's factor; divided by the valid-depth patches
  uint depth_reduce;  // SLAIM_DEPTH_REDUCE_*
};
SLAIM_CHECK_PUSH(PatchPush, (patch_count, side, rgb_scale, depth_weight, depth_reduce))

// keep_lowest.comp: 0 loss sums (colour, depth and KL of a slot, `stride` floats apart from
// `first`), 1 source floats, 2 kept (the lowest total, then the source's floats as they were).
struct KeepLowestPush {
  uint first;   // the slot's colour sum, in floats from the start of binding 0
  uint stride;  // floats between a slot's colour, depth and KL sums
  uint count;   // source floats copied
  uint reset;   // 1: keep this slot whatever was kept before
};
SLAIM_CHECK_PUSH(KeepLowestPush, (first, stride, count, reset))

SLAIM_SHADER_NAMESPACE_END

#endif
