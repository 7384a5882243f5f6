#include "slaim/render/renderer.hpp"

#include <cstring>
#include <stdexcept>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/limits.hpp"
#include "slaim/shaders/render.h"

namespace slaim::render {
namespace {
constexpr uint32_t kGroup = 64;
}  // namespace

Renderer::Renderer(gpu::Context& context, const RenderOptions& render, const loss::LossOptions& loss,
                   const SceneBox& box, uint32_t max_rays, uint32_t max_slots, uint32_t loss_slots,
                   uint32_t max_positions)
    : primitives_(context),
      pose_compose_(context.kernel<shaders::PoseComposePush>({"pose_compose", kGroup})),
      render_rays_(context.kernel<shaders::RaysPush>({"render_rays", kGroup})),
      march_count_(context.kernel<shaders::MarchPush>({"march_count", kGroup})),
      march_write_(context.kernel<shaders::MarchPush>({"march_write", kGroup})),
      composite_forward_(context.kernel<shaders::CompositePush>({"composite_forward", kGroup})),
      share_gather_forward_(context.kernel<shaders::ShareGatherPush>({"share_gather_forward", kGroup})),
      share_gather_backward_(context.kernel<shaders::ShareGatherPush>({"share_gather_backward", kGroup})),
      share_gather_tiled_forward_(context.kernel<shaders::ShareGatherTiledPush>({"share_gather_tiled_forward", kGroup})),
      share_gather_tiled_backward_(context.kernel<shaders::ShareGatherTiledPush>({"share_gather_tiled_backward", kGroup})),
      composite_backward_(context.kernel<shaders::CompositeBackwardPush>({"composite_backward", kGroup})),
      live_samples_(context.kernel<shaders::LiveSamplesPush>({"live_samples", kGroup})),
      pose_ray_gradients_(context.kernel<shaders::PoseRayPush>({"pose_ray_gradients", kGroup})),
      pose_reduce_(context.kernel<shaders::PoseReducePush>({"pose_reduce", kGroup})),
      render_(render),
      loss_(context, loss, std::max({max_rays, max_positions, 1u}), loss_slots),
      box_(box),
      max_rays_(max_rays),
      max_slots_(max_slots),
      max_positions_(std::max(max_rays, max_positions)) {
  if (max_rays == 0 || max_slots == 0) throw std::invalid_argument("renderer needs at least one ray and one slot");
  if (!(render.depth_band >= 0) || !(render.depth_band_behind >= 0) || !(render.cone_angle >= 0) ||
      !(render.fine_band >= 0))
    throw std::invalid_argument(
        "render.depth_band, render.depth_band_behind, render.cone_angle and render.fine_band must not be negative");
  uint64_t samples = uint64_t(max_rays) * render.max_samples_per_ray;
  gpu::check_device_demands(context.caps(), {{"the renderer's samples (" + std::to_string(max_rays) + " rays x " +
                                                   std::to_string(render.max_samples_per_ray) +
                                                   " render.max_samples_per_ray)",
                                               samples * 16, 0, 5}});
  auto make = [&](uint64_t bytes, const char* name) { return gpu::Buffer(context, std::max<uint64_t>(bytes, 16), name); };
  base_poses_ = make(max_slots * 48ull, "base poses");
  pose_states_ = make(max_slots * 96ull, "pose states");
  requests_ = make(max_rays * 16ull, "ray requests");
  slot_ranges_ = make(max_slots * 8ull, "slot ray ranges");
  rays_ = make(max_rays * 32ull, "rays");
  counts_ = make((max_rays + 1) * 4ull, "sample counts");
  offsets_ = make((max_rays + 1) * 4ull, "sample offsets");
  scan_scratch_ = make(gpu::Primitives::scan_scratch_bytes(max_rays + 1), "scan scratch");
  sample_count_ = make(4, "sample count");
  live_counts_ = make((max_rays + 1) * 4ull, "live sample counts");
  live_offsets_ = make((max_rays + 1) * 4ull, "live sample offsets");
  live_count_ = make(4, "live sample count");
  // Whole 16-byte texels: the weight gradients read four indices at a time.
  live_index_ = make((samples + 3) / 4 * 16, "live sample index");
  samples_ = make(samples * 16, "samples");
  sample_dt_ = make(samples * 4, "sample dt");
  density_ = make(samples * 4, "density");
  rgb_ = make(samples * 16, "rgb");
  weights_ = make(samples * 4, "weights");
  grad_density_ = make(samples * 4, "grad density");
  grad_rgb_ = make(samples * 16, "grad rgb");
  position_grad_ = make(samples * 16, "position gradients");
  ray_colour_ = make(max_rays * 16ull, "ray colour");
  depth_cells_ = make(max_rays * 16ull, "depth cells");
  grad_colour_ = make(max_rays * 16ull, "grad colour");
  grad_depth_ = make(max_rays * 4ull, "grad depth");
  kl_loss_ = make(max_rays * 4ull, "kl loss");
  ray_pose_grad_ = make(max_rays * 32ull, "ray pose gradients");
  patch_rays_ = make(max_positions_ * 4ull, "patch rays");
  inverse_offsets_ = make((max_rays + 1) * 4ull, "shared ray position offsets");
  inverse_positions_ = make(max_positions_ * 4ull, "shared ray positions");
  multiplicity_ = make(max_rays * 4ull, "ray multiplicity");
  patch_colour_ = make(max_positions_ * 16ull, "patch-major colour");
  patch_cells_ = make(max_positions_ * 16ull, "patch-major depth cells");
  patch_grad_colour_ = make(max_positions_ * 16ull, "patch-major grad colour");
  patch_grad_depth_ = make(max_positions_ * 4ull, "patch-major grad depth");
}


void Renderer::set_base_pose(uint32_t slot, const Eigen::Isometry3d& camera_to_world) {
  if (slot >= max_slots_) throw std::out_of_range("pose slot " + std::to_string(slot) + " out of range");
  float rows[12];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rows[4 * i + j] = static_cast<float>(camera_to_world.linear()(i, j));
    rows[4 * i + 3] = static_cast<float>(camera_to_world.translation()(i));
  }
  base_poses_.upload(rows, sizeof(rows), slot * sizeof(rows));
}

void Renderer::set_batch(gpu::Recorder& recorder, const loss::PatchBatch& batch, const Intrinsics& intrinsics) {
  if (batch.ray_count() == 0) throw std::invalid_argument("empty ray batch");
  if (batch.ray_count() > max_rays_ || batch.patch_ray_count() > max_positions_)
    throw std::invalid_argument("batch of " + std::to_string(batch.ray_count()) + " rays and " +
                                std::to_string(batch.patch_ray_count()) + " patch-major positions exceeds the renderer's " +
                                std::to_string(max_rays_) + " and " + std::to_string(max_positions_));
  if (batch.slot_ranges.size() > max_slots_) throw std::invalid_argument("batch uses more frame slots than allocated");
  const std::vector<uint32_t> multiplicity = loss::ray_multiplicities(batch);
  intrinsics_ = intrinsics;
  ray_count_ = batch.ray_count();
  slot_count_ = static_cast<uint32_t>(batch.slot_ranges.size());
  recorder.upload(requests_, batch.requests);
  loss_.set_batch(recorder, batch);
  std::vector<uint32_t> ranges;
  for (const auto& r : batch.slot_ranges) ranges.insert(ranges.end(), {r[0], r[1]});
  recorder.upload(slot_ranges_, ranges);

  patch_ray_count_ = batch.patch_ray_count();
  tiles_.reset();
  shares_rays_ = patch_ray_count_ != ray_count_;
  bool identity = !shares_rays_;
  for (uint32_t position = 0; identity && position < patch_ray_count_; ++position) identity = batch.ray_of(position) == position;
  // A permutation without sharing still needs the gathers; only the identity skips them.
  shares_rays_ = !identity;
  recorder.upload(multiplicity_, multiplicity);
  if (shares_rays_) {
    std::vector<uint32_t> offsets(ray_count_ + 1, 0u), positions(patch_ray_count_);
    for (uint32_t ray = 0; ray < ray_count_; ++ray) offsets[ray + 1] = offsets[ray] + multiplicity[ray];
    std::vector<uint32_t> next(offsets.begin(), offsets.end() - 1);
    for (uint32_t position = 0; position < patch_ray_count_; ++position) positions[next[batch.ray_of(position)]++] = position;
    recorder.upload(patch_rays_, batch.patch_rays);
    recorder.upload(inverse_offsets_, offsets);
    recorder.upload(inverse_positions_, positions);
  }
}

void Renderer::set_device_batch(gpu::Recorder& recorder, const loss::DevicePyramid& pyramid, const loss::PatchDraw& draw,
                                const Intrinsics& intrinsics) {
  const SlotDraw only{&pyramid, draw};
  set_device_batch(recorder, std::span<const SlotDraw>(&only, 1), intrinsics);
}

void Renderer::set_device_batch(gpu::Recorder& recorder, std::span<const SlotDraw> draws, const Intrinsics& intrinsics) {
  if (draws.empty()) throw std::invalid_argument("empty ray batch");
  const loss::TileLayout layout = loss::tile_layout(draws.front().draw.level, draws.front().draw.tile);
  uint64_t patches = 0;
  uint32_t slots = 0;
  for (const SlotDraw& d : draws) {
    if (!d.pyramid) throw std::invalid_argument("device batch: a draw without a pyramid");
    if (d.draw.level != layout.level || d.draw.tile != layout.tile)
      throw std::invalid_argument("device batch: draws at pyramid levels " + std::to_string(layout.level) + " and " +
                                  std::to_string(d.draw.level) + ", tiles of " + std::to_string(layout.tile) + " and " +
                                  std::to_string(d.draw.tile));
    if (d.draw.slot < slots) throw std::invalid_argument("device batch: draws must come in ascending slots, each once");
    if (d.draw.slot >= max_slots_) throw std::invalid_argument("device batch uses more frame slots than allocated");
    if (d.draw.patches % layout.patches_per_tile() != 0)
      throw std::invalid_argument("device batch: a draw of " + std::to_string(d.draw.patches) +
                                  " loss pixels is not whole tiles of " + std::to_string(layout.patches_per_tile()));
    slots = d.draw.slot + 1;
    patches += d.draw.patches;
  }
  const uint64_t tiles = patches / layout.patches_per_tile();
  const uint64_t rays = tiles * layout.rays_per_tile();
  const uint64_t positions = patches * layout.side * layout.side;
  if (positions == 0) throw std::invalid_argument("empty ray batch");
  if (rays > max_rays_ || positions > max_positions_)
    throw std::invalid_argument("device batch of " + std::to_string(rays) + " rays and " + std::to_string(positions) +
                                " patch-major positions exceeds the renderer's " + std::to_string(max_rays_) + " and " +
                                std::to_string(max_positions_));
  intrinsics_ = intrinsics;
  ray_count_ = static_cast<uint32_t>(rays);
  patch_ray_count_ = static_cast<uint32_t>(positions);
  slot_count_ = slots;
  shares_rays_ = layout.tile > 1;
  if (shares_rays_) tiles_ = layout;
  else tiles_.reset();
  loss_.set_device_batch(recorder, layout.level, static_cast<uint32_t>(patches));
  // The slot ranges are the only host words: inline in the command buffer, no staging.
  std::vector<uint32_t> ranges(2 * size_t(slot_count_), 0u);
  uint32_t first_patch = 0;
  for (const SlotDraw& d : draws) {
    if (d.draw.patches == 0) continue;
    d.pyramid->record_sample_patches(recorder, d.draw, requests_.range(0, rays * 16), multiplicity_.range(0, rays * 4),
                                     loss_.targets(), loss_.counts(), first_patch);
    ranges[2 * d.draw.slot] = first_patch / layout.patches_per_tile() * layout.rays_per_tile();
    first_patch += d.draw.patches;
    ranges[2 * d.draw.slot + 1] = first_patch / layout.patches_per_tile() * layout.rays_per_tile();
  }
  recorder.update(slot_ranges_.range(0, ranges.size() * 4), ranges.data(), static_cast<uint32_t>(ranges.size() * 4));
}

void Renderer::record_rays_and_samples(gpu::Recorder& recorder, gpu::BufferRange pose_offsets,
                                       const OccupancyGrid& occupancy) {
  if (occupancy.resolution() != render_.grid_resolution)
    throw std::invalid_argument("occupancy grid resolution differs from the renderer's");
  recorder.dispatch_items(pose_compose_, {base_poses_, pose_offsets, pose_states_}, shaders::PoseComposePush{max_slots_},
                          max_slots_);
  double inverse_side = 1.0 / box_.side();
  shaders::RaysPush ray_push{ray_count_,
                             float(intrinsics_.fx), float(intrinsics_.fy), float(intrinsics_.cx), float(intrinsics_.cy),
                             float(box_.minimum.x()), float(box_.minimum.y()), float(box_.minimum.z()),
                             float(inverse_side), render_.z_near, render_.z_far, render_.depth_band,
                             render_.depth_band_behind};
  recorder.dispatch_items(render_rays_, {requests_, pose_states_, rays_}, ray_push, ray_count_);

  const uint32_t coarse_block = render_.coarse_skip ? occupancy.coarse_block() : 0u;
  shaders::MarchPush march{ray_count_,
                           render_.max_samples_per_ray,
                           render_.grid_resolution,
                           render_.step,
                           coarse_block,
                           render_.guided_samples,
                           render_.fine_band,
                           render_.cone_angle,
                           render_.max_cone_step()};
  recorder.fill(counts_.range(0, (ray_count_ + 1) * 4ull), 0u);
  recorder.dispatch_items(march_count_, {rays_, occupancy.bits(), occupancy.coarse_bits(), requests_, counts_}, march,
                          ray_count_);
  primitives_.exclusive_scan(recorder, counts_, offsets_, ray_count_ + 1, scan_scratch_);
  // Every sample is live until the compositing says otherwise (its trailing zero included).
  recorder.copy(counts_.range(0, (ray_count_ + 1) * 4ull), live_counts_.range(0, (ray_count_ + 1) * 4ull));
  recorder.dispatch_items(march_write_,
                          {rays_, occupancy.bits(), occupancy.coarse_bits(), requests_, offsets_, samples_, sample_dt_},
                          march, ray_count_);
  // The total sits at offsets[ray_count], an offset no kernel may bind; its own buffer can be.
  recorder.copy(offsets_.range(uint64_t(ray_count_) * 4, 4), sample_count_.range());
}

void Renderer::record_composite(gpu::Recorder& recorder) {
  shaders::CompositePush composite{ray_count_, render_.transmittance_floor};
  recorder.dispatch_items(composite_forward_,
                          {offsets_, density_, rgb_, samples_, weights_, ray_colour_, requests_, depth_cells_, sample_dt_,
                           live_counts_},
                          composite, ray_count_);
}

void Renderer::record_loss_and_backward(gpu::Recorder& recorder, uint32_t loss_slot) {
  record_composite(recorder);

  // The pyramid and the patch losses work on patch-major positions.
  const gpu::Buffer& patch_colour = shares_rays_ ? patch_colour_ : ray_colour_;
  const gpu::Buffer& patch_cells = shares_rays_ ? patch_cells_ : depth_cells_;
  const gpu::Buffer& patch_grad_colour = shares_rays_ ? patch_grad_colour_ : grad_colour_;
  const gpu::Buffer& patch_grad_depth = shares_rays_ ? patch_grad_depth_ : grad_depth_;
  auto tiled_push = [&](uint32_t count) {
    return shaders::ShareGatherTiledPush{count, tiles_->tile, tiles_->side, tiles_->stride, tiles_->ray_side};
  };
  if (tiles_) {
    recorder.dispatch_items(share_gather_tiled_forward_, {ray_colour_, depth_cells_, patch_colour_, patch_cells_},
                            tiled_push(patch_ray_count_), patch_ray_count_);
  } else if (shares_rays_) {
    recorder.dispatch_items(share_gather_forward_, {patch_rays_, ray_colour_, depth_cells_, patch_colour_, patch_cells_},
                            shaders::ShareGatherPush{patch_ray_count_}, patch_ray_count_);
  }

  loss_.record(recorder, patch_colour, patch_cells, patch_grad_colour, patch_grad_depth);
  if (tiles_) {
    recorder.dispatch_items(share_gather_tiled_backward_, {patch_grad_colour_, patch_grad_depth_, grad_colour_, grad_depth_},
                            tiled_push(ray_count_), ray_count_);
  } else if (shares_rays_) {
    recorder.dispatch_items(share_gather_backward_,
                            {inverse_offsets_, inverse_positions_, patch_grad_colour_, patch_grad_depth_, grad_colour_, grad_depth_},
                            shaders::ShareGatherPush{ray_count_}, ray_count_);
  }

  const loss::KlTerms kl = loss_.kl_terms();
  shaders::CompositeBackwardPush backward{ray_count_,   kl.weight,      kl.target,       kl.sharpness,
                                          kl.sigma,     kl.integral_a, kl.integral_b,   kl.log_epsilon,
                                          kl.support,   render_.transmittance_floor};
  recorder.dispatch_items(composite_backward_,
                          {offsets_, density_, rgb_, samples_, weights_, requests_, grad_colour_, grad_depth_,
                           grad_density_, grad_rgb_, kl_loss_, sample_dt_, multiplicity_, loss_.counts()},
                          backward, ray_count_);

  loss_.record_sums(recorder, kl_loss_, ray_count_, loss_slot);
}

void Renderer::record_live_samples(gpu::Recorder& recorder) {
  primitives_.exclusive_scan(recorder, live_counts_, live_offsets_, ray_count_ + 1, scan_scratch_);
  recorder.copy(live_offsets_.range(uint64_t(ray_count_) * 4, 4), live_count_.range());
  recorder.dispatch_items(live_samples_, {offsets_, live_counts_, live_offsets_, live_index_},
                          shaders::LiveSamplesPush{ray_count_}, ray_count_);
}

void Renderer::record_pose_gradients(gpu::Recorder& recorder, gpu::BufferRange pose_offset_gradients) {
  recorder.dispatch_items(pose_ray_gradients_, {rays_, offsets_, samples_, position_grad_, ray_pose_grad_, live_counts_},
                          shaders::PoseRayPush{ray_count_, float(1.0 / box_.side())}, ray_count_);
  recorder.dispatch(pose_reduce_, {ray_pose_grad_, slot_ranges_, pose_states_, pose_offset_gradients},
                    shaders::PoseReducePush{slot_count_}, slot_count_);
}
}  // namespace slaim::render
