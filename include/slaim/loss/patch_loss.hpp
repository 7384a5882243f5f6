#pragma once
// The coarse-to-fine loss on the device (paper Sec. 3.3): rendered depth reduced through the
// Gaussian pyramid, colour and depth of each patch compared with the frame's level-l pixel,
// their gradients back to the patch's level-0 rays, and the sums of every term. The KL term
// needs each ray's samples, so the compositing backward pass adds it per ray with the settings
// this module gives (kl_terms) and the module sums it.
#include <array>
#include <cstdint>
#include <vector>

#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/kernel.hpp"
#include "slaim/gpu/primitives.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/loss/pyramid.hpp"
#include "slaim/loss/termination_target.hpp"
#include "slaim/shaders/loss.h"

namespace slaim::loss {

// How the depth of a loss pixel above level 0 is made from its patch's level-0 depths.
//   Median: the median chain of the paper's text (each reduce takes the lower median of the
//     valid values of its 5x5 window), for the ground truth and the rendering alike; the
//     gradient reaches the one ray the chain chose.
//   Gaussian: the composed 5-tap weights over the rays whose measured depth is valid,
//     renormalised, for the measured and the rendered depth alike (the authors' code blurs
//     depth with the colour's kernel, skipping invalid measurements); the gradient reaches every
//     such ray of the patch in proportion to its weight.
enum class DepthReduce { Median, Gaussian };

struct LossOptions {
  float lambda_depth = 1.0f;
  DepthReduce depth_reduce = DepthReduce::Median;
  float lambda_kl = 10.0f;
  TerminationTarget target = TerminationTarget::Sech2;
  double sharpness = 10000.0;  // S
  double sigma = 0.02;         // sigma_d, metres
  float log_epsilon = 1e-5f;
};

struct LossValues {
  double rgb = 0, depth = 0, kl = 0;
  double total() const { return rgb + depth + kl; }
};

// The KL term's settings for the current batch, as the compositing backward pass takes them.
struct KlTerms {
  float weight = 0;  // lambda_KL; the kernel divides it by the batch's valid-depth positions (counts())
  uint32_t target = 0;  // SLAIM_KL_TARGET_* of shaders/loss.h
  float sharpness = 0, sigma = 0, integral_a = 0, integral_b = 0, log_epsilon = 0;
  float support = 0;  // the target is zero beyond support * sigma from its centre
};

// The shader code of a termination target (SLAIM_KL_TARGET_*).
uint32_t kl_target_code(TerminationTarget target);

class PatchLoss {
 public:
  // max_positions bounds the patch-major positions (patches x side^2) of a batch; loss_slots
  // is how many iterations' sums one recording can keep (one slot per iteration of a phase).
  PatchLoss(gpu::Context& context, const LossOptions& options, uint32_t max_positions, uint32_t loss_slots = 1);

  const LossOptions& options() const { return options_; }

  // The batch's level-l targets and the pyramid weights, uploaded at this point of the
  // recording, for the record() calls that follow.
  void set_batch(gpu::Recorder& recorder, const PatchBatch& batch);
  // A batch of `patches` patches at `level` whose targets (targets()) and counts (counts()) the
  // device writes after this call in the recording (DevicePyramid::record_sample_patches);
  // the counts are zeroed here.
  void set_device_batch(gpu::Recorder& recorder, uint32_t level, uint32_t patches);
  // The batch's level-l targets (vec4 rgb, depth per patch) and its counts (uint patches with a
  // valid target depth, uint patch-major positions with a valid measured depth).
  gpu::BufferRange targets() const { return targets_; }
  gpu::BufferRange counts() const { return counts_.range(0, 8); }
  KlTerms kl_terms() const;
  // Factors on the colour and the depth term and the KL weight for the records that follow (a
  // phase's schedule sets them per iteration); until set: 1, 1 and options().lambda_kl.
  void set_term_weights(float colour, float depth, float lambda_kl);

  // From patch-major colour (vec4 rgb, opacity) and depth cells (vec4 depth, ray index bits,
  // measured depth or 0, samples; as the compositing writes them): the per-patch losses and, per patch-major
  // position, dL/d(colour) (vec4) and dL/d(depth) (float).
  void record(gpu::Recorder& recorder, gpu::BufferRange colour, gpu::BufferRange depth_cells,
              gpu::BufferRange grad_colour, gpu::BufferRange grad_depth);
  // Sums the colour and depth losses of record() and the per-ray KL terms (float[ray_count])
  // into `slot`, which read_values(slot) returns after submission.
  void record_sums(gpu::Recorder& recorder, gpu::BufferRange kl_per_ray, uint32_t ray_count, uint32_t slot = 0);
  // After record_sums(slot): when the slot's total (colour + depth + KL) is finite and below the
  // total in kept[0], or when `reset`, writes the total to kept[0] and copies `count` floats of
  // `source` (what the iteration was evaluated at) to kept[1..count]. `kept` holds 1 + count
  // floats; count is at most kMaxKeptFloats.
  static constexpr uint32_t kMaxKeptFloats = 64;
  void record_keep_lowest(gpu::Recorder& recorder, uint32_t slot, gpu::BufferRange source, uint32_t count,
                          gpu::BufferRange kept, bool reset);
  uint32_t loss_slots() const { return loss_slots_; }
  LossValues read_values(uint32_t slot = 0) const;
  // Slots 0..count-1 in one read.
  std::vector<LossValues> read_values_of_slots(uint32_t count) const;

 private:
  // Patch count and level of the batch.
  void set_shape(uint32_t level, uint32_t patches);
  // The composed 5-tap kernel of the batch's level (side^2 weights, patch-local row-major).
  gpu::BufferRange level_reduce_weights() const;

  gpu::Primitives primitives_;
  gpu::KernelRef<shaders::DepthReducePush> depth_reduce_;
  gpu::KernelRef<shaders::PatchPush> patch_loss_, patch_backward_;
  gpu::KernelRef<shaders::KeepLowestPush> keep_lowest_;
  LossOptions options_;
  Sech2Target sech2_;
  uint32_t max_positions_, loss_slots_;
  float colour_weight_ = 1, depth_weight_ = 1, lambda_kl_ = 0;
  static constexpr uint32_t kMaxPyramidLevel = 3;  // the options' largest pyramid_level
  std::array<VkDeviceSize, kMaxPyramidLevel + 1> reduce_weight_offsets_{};
  uint32_t patch_count_ = 0, side_ = 1, level_ = 0;
  gpu::Buffer counts_, targets_, reduce_weights_, reduce_a_, reduce_b_, rgb_losses_, depth_losses_, reduced_colour_;
  gpu::Buffer loss_sums_, reduce_scratch_;
};

}  // namespace slaim::loss
