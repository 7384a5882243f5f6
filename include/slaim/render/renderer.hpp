#pragma once
// Everything between a batch of pixels with their camera poses and a scalar loss, on the GPU
// (paper Sec. 3.1-3.3). The field is evaluated by the caller between the phases, so the
// renderer works with any field that reads sample positions and writes density and colour.
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "slaim/frame.hpp"
#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/primitives.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/loss/device_pyramid.hpp"
#include "slaim/loss/patch_loss.hpp"
#include "slaim/loss/pyramid.hpp"
#include "slaim/render/occupancy.hpp"
#include "slaim/shaders/render.h"

namespace slaim::render {

struct RenderOptions {
  float step = std::sqrt(3.0f) / 1024.0f;  // unit-cube length between samples
  uint32_t max_samples_per_ray = 128;
  uint32_t grid_resolution = 128;
  float transmittance_floor = 1e-4f;
  float z_near = 0.05f, z_far = 12.0f;  // metres along the camera axis
  // Rays with a measured depth d sample only within d +- depth_band (metres); 0 marches the
  // whole ray from z_near through the grid. A band must cover the KL target's support (about
  // 10 sigma_d in front of the depth); density outside it is never trained.
  float depth_band = 0.25f;
  // With depth_band 0, rays with a measured depth d stop at d + depth_band_behind (metres; 0 =
  // the whole ray): in a map in use a ray has turned opaque by then, so what lies further only
  // costs field evaluations; in front of the depth the whole ray is marched.
  float depth_band_behind = 0.0f;
  // Steps grow with the unit-cube distance t from the camera: dt = clamp(t * cone_angle, step,
  // cone_max_step(grid_resolution)); 0 = fixed steps.
  float cone_angle = 0.0f;
  // Rays with a measured depth take guided_samples evenly spaced samples within fine_band
  // metres either side of it (in occupied cells; 0 = off), reserved out of max_samples_per_ray
  // so that occupied cells met earlier cannot use them up; each sample carries its own dt into
  // the compositing.
  uint32_t guided_samples = 0;
  float fine_band = 0.05f;
  // The largest cone step: one occupancy cell's diagonal (as instant-ngp's single cascade), so a
  // step never crosses more than a cell; never below `step`.
  float max_cone_step() const { return std::max(step, std::sqrt(3.0f) / float(grid_resolution)); }
  // The marcher crosses empty coarse cells of the occupancy grid in one jump (same samples).
  bool coarse_skip = true;
  // Mapping iterations between density updates of the occupancy grid; 0 keeps the grid at the
  // keyframe-forced cells.
  uint32_t occupancy_update_interval = 0;
  OccupancyUpdate occupancy;
};

class Renderer {
 public:
  // loss_slots: iterations one recording can keep the losses of (see record_loss_and_backward);
  // max_positions: the most patch-major positions of a batch (0: max_rays), more than its rays
  // when overlapping patches share them (tiles of loss pixels, see loss::TileLayout).
  Renderer(gpu::Context& context, const RenderOptions& render, const loss::LossOptions& loss, const SceneBox& box,
           uint32_t max_rays, uint32_t max_slots, uint32_t loss_slots = 1, uint32_t max_positions = 0);

  const RenderOptions& render_options() const { return render_; }
  const loss::LossOptions& loss_options() const { return loss_.options(); }
  const SceneBox& box() const { return box_; }
  uint32_t max_samples() const { return max_rays_ * render_.max_samples_per_ray; }

  // The batch (level-0 rays of its patches), uploaded at this point of the recording for the
  // phases recorded after it, so that every iteration of a phase can have its own batch in one
  // submission. max_rays bounds the batch's rays and max_positions its patch-major positions;
  // shared rays are rendered once.
  void set_batch(gpu::Recorder& recorder, const loss::PatchBatch& batch, const Intrinsics& intrinsics);
  // The same for a batch drawn on the device from a frame's pyramid (all in draw.slot; one ray
  // per patch-major position, or a tile's shared rays): the batch never exists on the host.
  void set_device_batch(gpu::Recorder& recorder, const loss::DevicePyramid& pyramid, const loss::PatchDraw& draw,
                        const Intrinsics& intrinsics);
  // A batch drawn on the device from several frames' pyramids, one draw each, at one level and
  // tile and in ascending slots; draws of no patches are skipped.
  struct SlotDraw {
    const loss::DevicePyramid* pyramid = nullptr;
    loss::PatchDraw draw;
  };
  void set_device_batch(gpu::Recorder& recorder, std::span<const SlotDraw> draws, const Intrinsics& intrinsics);
  // Factors on the colour and depth losses and the KL weight for what is recorded next.
  void set_term_weights(float colour, float depth, float lambda_kl) { loss_.set_term_weights(colour, depth, lambda_kl); }
  // Host side, between submissions: the pose of a frame slot that offsets apply to.
  void set_base_pose(uint32_t slot, const Eigen::Isometry3d& camera_to_world);

  // Phase 1: poses (base + offsets), rays, marching with compaction. Afterwards
  // sample_positions() holds vec4(unit xyz, z), sample_dt() each sample's step length (unit
  // cube) and sample_count() the device-side count.
  void record_rays_and_samples(gpu::Recorder& recorder, gpu::BufferRange pose_offsets,
                               const OccupancyGrid& occupancy);
  // Phase 2 of a rendering that no gradients follow (after the field wrote density() and
  // rgb()): compositing alone, into ray_colour_buffer() and depth_cell_buffer().
  void record_composite(gpu::Recorder& recorder);
  // Phase 2 (after the field wrote density() and rgb()): compositing, the loss module's pyramid
  // losses, the KL term and their gradients; fills grad_density() and grad_rgb() for the
  // field's backward pass. The loss values go to `loss_slot` (< loss_slots()).
  void record_loss_and_backward(gpu::Recorder& recorder, uint32_t loss_slot = 0);
  // Between phases 2 and 3: the live samples, those before each ray's early stop in the
  // compositing (the others have exactly zero gradients), as live_sample_index() (uint each,
  // ray by ray, in order along the ray) and their device-side count live_sample_count(), for a
  // field backward pass over them alone (NeuralField::record_backward's sample_index).
  void record_live_samples(gpu::Recorder& recorder);
  // Phase 3 (after the field wrote position_gradients() for the live samples, or all):
  // adds dL/d(pose offset) of every slot of the batch into `pose_offset_gradients` (6 floats
  // per slot). Without a compositing since the march, every sample counts as live.
  void record_pose_gradients(gpu::Recorder& recorder, gpu::BufferRange pose_offset_gradients);

  // After submission: one slot's losses, or those of slots 0..count-1 in one read.
  // loss::PatchLoss::record_keep_lowest over this renderer's loss slots.
  void record_keep_lowest_loss(gpu::Recorder& recorder, uint32_t loss_slot, gpu::BufferRange source, uint32_t count,
                               gpu::BufferRange kept, bool reset) {
    loss_.record_keep_lowest(recorder, loss_slot, source, count, kept, reset);
  }
  uint32_t loss_slots() const { return loss_.loss_slots(); }
  loss::LossValues read_losses(uint32_t loss_slot = 0) const { return loss_.read_values(loss_slot); }
  std::vector<loss::LossValues> read_losses_of_slots(uint32_t count) const { return loss_.read_values_of_slots(count); }

  gpu::BufferRange sample_positions() const { return samples_; }
  gpu::BufferRange sample_count() const { return sample_count_; }  // one uint32 on the device
  gpu::BufferRange sample_dt() const { return sample_dt_; }
  gpu::BufferRange density() const { return density_; }
  gpu::BufferRange rgb() const { return rgb_; }
  gpu::BufferRange grad_density() const { return grad_density_; }
  gpu::BufferRange grad_rgb() const { return grad_rgb_; }
  gpu::BufferRange position_gradients() const { return position_grad_; }
  gpu::BufferRange live_sample_index() const { return live_index_; }
  gpu::BufferRange live_sample_count() const { return live_count_; }  // one uint32 on the device

  // Where a field (or a test) writes its outputs.
  gpu::Buffer& density_buffer() { return density_; }
  gpu::Buffer& rgb_buffer() { return rgb_; }
  gpu::Buffer& position_gradient_buffer() { return position_grad_; }

  // Device buffers of the last iteration, for tests and diagnostics. Colour and depth cells
  // are per ray (the batch's distinct rays).
  const gpu::Buffer& ray_colour_buffer() const { return ray_colour_; }
  const gpu::Buffer& depth_cell_buffer() const { return depth_cells_; }
  const gpu::Buffer& offsets_buffer() const { return offsets_; }
  const gpu::Buffer& rays_buffer() const { return rays_; }
  const gpu::Buffer& pose_state_buffer() const { return pose_states_; }
  const gpu::Buffer& weights_buffer() const { return weights_; }
  uint32_t ray_count() const { return ray_count_; }
  uint32_t patch_ray_count() const { return patch_ray_count_; }
  // Whether the current batch has rays used by more than one patch-major position.
  bool shares_rays() const { return shares_rays_; }

 private:
  gpu::Primitives primitives_;
  gpu::KernelRef<shaders::PoseComposePush> pose_compose_;
  gpu::KernelRef<shaders::RaysPush> render_rays_;
  gpu::KernelRef<shaders::MarchPush> march_count_, march_write_;
  gpu::KernelRef<shaders::CompositePush> composite_forward_;
  gpu::KernelRef<shaders::ShareGatherPush> share_gather_forward_, share_gather_backward_;
  gpu::KernelRef<shaders::ShareGatherTiledPush> share_gather_tiled_forward_, share_gather_tiled_backward_;
  gpu::KernelRef<shaders::CompositeBackwardPush> composite_backward_;
  gpu::KernelRef<shaders::LiveSamplesPush> live_samples_;
  gpu::KernelRef<shaders::PoseRayPush> pose_ray_gradients_;
  gpu::KernelRef<shaders::PoseReducePush> pose_reduce_;
  RenderOptions render_;
  loss::PatchLoss loss_;
  SceneBox box_;
  uint32_t max_rays_, max_slots_, max_positions_;
  Intrinsics intrinsics_;
  uint32_t ray_count_ = 0, slot_count_ = 0, patch_ray_count_ = 0;
  bool shares_rays_ = false;
  // A device batch of tiles larger than one pixel: its rays are shared by the layout, not an index.
  std::optional<loss::TileLayout> tiles_;

  gpu::Buffer base_poses_, pose_states_, requests_, slot_ranges_;
  gpu::Buffer rays_, counts_, offsets_, scan_scratch_, sample_count_;
  gpu::Buffer live_counts_, live_offsets_, live_count_, live_index_;
  gpu::Buffer samples_, sample_dt_, density_, rgb_, weights_, grad_density_, grad_rgb_, position_grad_;
  gpu::Buffer ray_colour_, depth_cells_, grad_colour_, grad_depth_, kl_loss_, ray_pose_grad_;
  // Sharing: position -> ray, the inverse index (CSR: per ray its positions, increasing), the
  // per-ray multiplicity, and the patch-major copies the pyramid and patch losses work on.
  gpu::Buffer patch_rays_, inverse_offsets_, inverse_positions_, multiplicity_;
  gpu::Buffer patch_colour_, patch_cells_, patch_grad_colour_, patch_grad_depth_;
};

}  // namespace slaim::render
