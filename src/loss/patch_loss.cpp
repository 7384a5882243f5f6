#include "slaim/loss/patch_loss.hpp"

#include <stdexcept>

#include "slaim/gpu/context.hpp"

namespace slaim::loss {
namespace {
constexpr uint32_t kGroup = 64;
}  // namespace

uint32_t kl_target_code(TerminationTarget target) {
  switch (target) {
    case TerminationTarget::Sech2: return SLAIM_KL_TARGET_SECH2;
    case TerminationTarget::Gaussian: return SLAIM_KL_TARGET_GAUSSIAN;
    case TerminationTarget::None: return SLAIM_KL_TARGET_NONE;
  }
  throw std::invalid_argument("unknown termination target");
}

PatchLoss::PatchLoss(gpu::Context& context, const LossOptions& options, uint32_t max_positions, uint32_t loss_slots)
    : primitives_(context),
      depth_reduce_(context.kernel<shaders::DepthReducePush>({"depth_reduce", kGroup})),
      patch_loss_(context.kernel<shaders::PatchPush>({"patch_loss", kGroup})),
      patch_backward_(context.kernel<shaders::PatchPush>({"patch_backward", kGroup})),
      keep_lowest_(context.kernel<shaders::KeepLowestPush>({"keep_lowest", 1})),
      options_(options),
      sech2_(options.sharpness, options.sigma),
      max_positions_(max_positions),
      loss_slots_(loss_slots),
      lambda_kl_(options.lambda_kl) {
  if (max_positions == 0) throw std::invalid_argument("the patch loss needs room for at least one position");
  if (loss_slots == 0) throw std::invalid_argument("the patch loss needs at least one loss slot");
  auto make = [&](uint64_t bytes, const char* name) { return gpu::Buffer(context, std::max<uint64_t>(bytes, 16), name); };
  counts_ = make(16, "patch batch counts");
  targets_ = make(max_positions * 16ull, "patch targets");
  // The composed kernel of every level, made once: a batch only chooses its level's range.
  // The kernel is separable; entry (i, j) multiplies row i, column j of the patch.
  std::vector<float> weights;
  for (uint32_t level = 0; level <= kMaxPyramidLevel; ++level) {
    weights.resize(gpu::align_binding(weights.size() * 4) / 4);
    reduce_weight_offsets_[level] = weights.size() * 4;
    const std::vector<double> kernel = composed_kernel(level);
    for (double row : kernel)
      for (double column : kernel) weights.push_back(static_cast<float>(row * column));
  }
  reduce_weights_ = make(weights.size() * 4ull, "pyramid weights");
  reduce_weights_.upload(weights);
  reduce_a_ = make(max_positions * 16ull, "depth reduce a");
  reduce_b_ = make(max_positions * 16ull, "depth reduce b");
  rgb_losses_ = make(max_positions * 4ull, "patch colour losses");
  depth_losses_ = make(max_positions * 4ull, "patch depth losses");
  reduced_colour_ = make(max_positions * 16ull, "reduced colour");
  loss_sums_ = make(uint64_t(loss_slots) * 3 * gpu::kBindingAlignment, "loss sums");
  reduce_scratch_ = make(gpu::Primitives::reduce_scratch_bytes(max_positions), "loss reduce scratch");
}

void PatchLoss::set_batch(gpu::Recorder& recorder, const PatchBatch& batch) {
  if (batch.patch_ray_count() > max_positions_)
    throw std::invalid_argument("batch of " + std::to_string(batch.patch_ray_count()) +
                                " patch rays exceeds the loss's " + std::to_string(max_positions_));
  set_shape(batch.level, batch.patch_count());
  recorder.upload(targets_, batch.targets);
  recorder.upload(counts_, std::vector<uint32_t>{batch.valid_depth_patches, batch.valid_depth_rays});
}

void PatchLoss::set_device_batch(gpu::Recorder& recorder, uint32_t level, uint32_t patches) {
  const uint32_t side = receptive_field_side(level);
  if (uint64_t(patches) * side * side > max_positions_)
    throw std::invalid_argument(std::to_string(patches) + " patches at pyramid level " + std::to_string(level) +
                                " exceed the loss's " + std::to_string(max_positions_) + " positions");
  set_shape(level, patches);
  recorder.fill(counts_.range(0, 8), 0u);
}

void PatchLoss::set_shape(uint32_t level, uint32_t patches) {
  if (level > kMaxPyramidLevel)
    throw std::invalid_argument("pyramid level " + std::to_string(level) + " is beyond the loss's " +
                                std::to_string(kMaxPyramidLevel));
  patch_count_ = patches;
  side_ = receptive_field_side(level);
  level_ = level;
}

gpu::BufferRange PatchLoss::level_reduce_weights() const {
  return reduce_weights_.range(reduce_weight_offsets_[level_], VkDeviceSize(side_) * side_ * 4);
}

void PatchLoss::set_term_weights(float colour, float depth, float lambda_kl) {
  if (!(colour >= 0) || !(depth >= 0) || !(lambda_kl >= 0))
    throw std::invalid_argument("loss term weights must not be negative");
  colour_weight_ = colour;
  depth_weight_ = depth;
  lambda_kl_ = lambda_kl;
}

KlTerms PatchLoss::kl_terms() const {
  KlTerms terms;
  terms.weight = lambda_kl_;
  terms.target = kl_target_code(options_.target);
  terms.sharpness = float(options_.sharpness);
  terms.sigma = float(options_.sigma);
  terms.integral_a = float(sech2_.integral_a());
  terms.integral_b = float(sech2_.integral_b());
  terms.log_epsilon = options_.log_epsilon;
  terms.support = float(Sech2Target::kSupport);
  return terms;
}

void PatchLoss::record(gpu::Recorder& recorder, gpu::BufferRange colour, gpu::BufferRange depth_cells,
                       gpu::BufferRange grad_colour, gpu::BufferRange grad_depth) {
  // Median depth: level-0 cells -> ... -> one cell per patch. The Gaussian one reads the
  // level-0 cells themselves (at level 0 the two are the same).
  const bool gaussian_depth = options_.depth_reduce == DepthReduce::Gaussian && level_ > 0;
  gpu::BufferRange input = depth_cells;
  const gpu::Buffer* outputs[2] = {&reduce_a_, &reduce_b_};
  uint32_t side = side_;
  for (uint32_t l = 0; l < level_ && !gaussian_depth; ++l) {
    uint32_t side_out = (side - 5) / 2 + 1;
    gpu::BufferRange output = outputs[l % 2]->range();
    shaders::DepthReducePush push{patch_count_, side, side_out};
    recorder.dispatch_items(depth_reduce_, {input, output}, push, uint64_t(patch_count_) * side_out * side_out);
    input = output;
    side = side_out;
  }
  const gpu::BufferRange reduced_depth = input;

  shaders::PatchPush patch{patch_count_, side_, colour_weight_ / patch_count_, depth_weight_ * options_.lambda_depth,
                           gaussian_depth ? SLAIM_DEPTH_REDUCE_GAUSSIAN : SLAIM_DEPTH_REDUCE_MEDIAN};
  recorder.dispatch_items(patch_loss_,
                          {targets_, level_reduce_weights(), colour, reduced_depth, rgb_losses_, depth_losses_, reduced_colour_,
                           counts()},
                          patch, patch_count_);
  recorder.dispatch_items(patch_backward_,
                          {targets_, level_reduce_weights(), reduced_colour_, reduced_depth, grad_colour, grad_depth, counts()},
                          patch, uint64_t(patch_count_) * side_ * side_);
}

void PatchLoss::record_sums(gpu::Recorder& recorder, gpu::BufferRange kl_per_ray, uint32_t ray_count, uint32_t slot) {
  if (slot >= loss_slots_)
    throw std::out_of_range("loss slot " + std::to_string(slot) + " of " + std::to_string(loss_slots_));
  const VkDeviceSize a = gpu::kBindingAlignment, base = 3 * a * slot;
  primitives_.reduce_sum(recorder, rgb_losses_, patch_count_, loss_sums_.range(base, 4), reduce_scratch_);
  primitives_.reduce_sum(recorder, depth_losses_, patch_count_, loss_sums_.range(base + a, 4), reduce_scratch_);
  primitives_.reduce_sum(recorder, kl_per_ray, ray_count, loss_sums_.range(base + 2 * a, 4), reduce_scratch_);
}

void PatchLoss::record_keep_lowest(gpu::Recorder& recorder, uint32_t slot, gpu::BufferRange source, uint32_t count,
                                   gpu::BufferRange kept, bool reset) {
  if (slot >= loss_slots_)
    throw std::out_of_range("loss slot " + std::to_string(slot) + " of " + std::to_string(loss_slots_));
  if (count == 0 || count > kMaxKeptFloats)
    throw std::invalid_argument("keep_lowest copies 1 to " + std::to_string(kMaxKeptFloats) + " floats, not " +
                                std::to_string(count));
  if (source.size < 4ull * count || kept.size < 4ull * (count + 1))
    throw std::invalid_argument("keep_lowest of " + std::to_string(count) + " floats needs a source of " +
                                std::to_string(count) + " and a kept range of " + std::to_string(count + 1) + " floats");
  const uint32_t a = static_cast<uint32_t>(gpu::kBindingAlignment / 4);
  recorder.dispatch_items(keep_lowest_, {loss_sums_, source, kept},
                          shaders::KeepLowestPush{3 * a * slot, a, count, reset ? 1u : 0u}, 1);
}

LossValues PatchLoss::read_values(uint32_t slot) const {
  if (slot >= loss_slots_)
    throw std::out_of_range("loss slot " + std::to_string(slot) + " of " + std::to_string(loss_slots_));
  const VkDeviceSize a = gpu::kBindingAlignment;
  std::vector<float> sums = loss_sums_.download<float>(3 * a * slot / 4, 2 * a / 4 + 1);
  return {sums[0], sums[a / 4], sums[2 * a / 4]};
}

std::vector<LossValues> PatchLoss::read_values_of_slots(uint32_t count) const {
  if (count > loss_slots_)
    throw std::out_of_range(std::to_string(count) + " loss slots of " + std::to_string(loss_slots_));
  std::vector<LossValues> values;
  if (count == 0) return values;
  const VkDeviceSize a = gpu::kBindingAlignment / 4;
  const std::vector<float> sums = loss_sums_.download<float>(0, 3 * a * count);
  for (uint32_t slot = 0; slot < count; ++slot) {
    const float* s = &sums[3 * a * slot];
    values.push_back({s[0], s[a], s[2 * a]});
  }
  return values;
}

}  // namespace slaim::loss
