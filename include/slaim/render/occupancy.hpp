#pragma once
// The occupancy grid over the unit cube (paper Sec. 3.1). Three parts decide which cells the
// marcher samples:
//   - forced cells (host): hit by a keyframe's back-projected depth, dilated; always occupied;
//   - the seen mask (host): cells inside some keyframe's frustum; nothing outside is sampled;
//   - optical thickness v per cell (device): v = max(decay v, sigma dt) from the samples of
//     mapping iterations; a seen cell is occupied while v > min(threshold_cap, mean v).
// The marcher reads the fine bitfield and a coarse level (one bit per kCoarseBlock^3 fine
// cells) that lets it cross large empty regions in one jump.
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "slaim/frame.hpp"
#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/primitives.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/shaders/render.h"

namespace slaim::render {

// Axis-aligned scene bounds in metres, mapped to the unit cube with one scale for all axes
// (the longest side) so that densities stay isotropic.
struct SceneBox {
  Eigen::Vector3d minimum = Eigen::Vector3d::Constant(-1.0);
  Eigen::Vector3d maximum = Eigen::Vector3d::Constant(1.0);
  double side() const { return (maximum - minimum).maxCoeff(); }
  Eigen::Vector3d to_unit(const Eigen::Vector3d& x) const { return (x - minimum) / side(); }
};

struct OccupancyUpdate {
  float decay = 0.95f;          // per update, on every cell
  float threshold_cap = 0.01f;  // occupied when v > min(threshold_cap, mean v)
  float seed = 0.02f;           // v of a cell when a frustum first covers it (above the cap: sampled until carved)
};

// Coarse level of a fine bitfield: bit (cz * C + cy) * C + cx is the OR of the block^3 fine cells
// of that coarse cell, C = resolution / block. Resolution a multiple of block, block 8.
std::vector<uint32_t> coarse_occupancy(const std::vector<uint32_t>& fine, uint32_t resolution, uint32_t block);

class OccupancyGrid {
 public:
  static constexpr uint32_t kCoarseBlock = 8;

  OccupancyGrid(gpu::Context& context, uint32_t resolution);
  uint32_t resolution() const { return resolution_; }
  uint32_t cell_count() const { return resolution_ * resolution_ * resolution_; }
  // Fine cells per coarse cell side; 0 (no coarse level) when the resolution is not a multiple of kCoarseBlock.
  uint32_t coarse_block() const { return coarse_block_; }

  // Forced cells, on the host until upload().
  void clear();
  void fill();
  void mark_depth(const Frame& frame, const Eigen::Isometry3d& camera_to_world, const SceneBox& box,
                  uint32_t dilation_cells, uint32_t pixel_stride = 2);
  void mark_cell(uint32_t x, uint32_t y, uint32_t z);
  bool occupied(uint32_t x, uint32_t y, uint32_t z) const;  // forced
  size_t occupied_count() const;                            // forced cells
  // The forced bits, one per cell, cell (z * R + y) * R + x at bit cell % 32 of word cell / 32.
  const std::vector<uint32_t>& host_bits() const { return forced_; }

  // The seen mask, on the host until upload(). Cells whose box reaches into the frustum
  // [z_near, z_far] of the camera count as seen.
  void mark_frustum(const Intrinsics& intrinsics, const Eigen::Isometry3d& camera_to_world, const SceneBox& box,
                    float z_near, float z_far);
  void mark_all_seen();
  bool seen(uint32_t x, uint32_t y, uint32_t z) const;
  const std::vector<uint32_t>& host_seen_bits() const { return seen_; }

  // Replaces the forced and seen bits (a restored checkpoint); no cell counts as newly seen.
  void restore_host_bits(const std::vector<uint32_t>& forced, const std::vector<uint32_t>& seen);

  // Uploads forced and seen bits. The marcher's bits become the forced cells (and their coarse
  // level) until record_refresh() combines them with the thickness.
  void upload();

  // Device side, recorded into the caller's recorder. record_refresh seeds the cells first seen
  // since the last refresh, thresholds the thickness against its mean and rebuilds the fine and
  // coarse bits. record_update first decays every cell and scatters max(v, sigma dt) from the
  // samples of an iteration (counted on the device), then refreshes.
  void record_refresh(gpu::Recorder& recorder, const OccupancyUpdate& settings);
  void record_update(gpu::Recorder& recorder, gpu::BufferRange samples, gpu::BufferRange density,
                     gpu::BufferRange sample_dt, gpu::BufferRange sample_count, const OccupancyUpdate& settings);

  const gpu::Buffer& bits() const { return bits_buffer_; }
  const gpu::Buffer& coarse_bits() const { return coarse_buffer_; }
  const gpu::Buffer& thickness() const { return thickness_buffer_; }
  std::vector<float> download_thickness() const;
  void upload_thickness(const std::vector<float>& thickness);
  std::vector<uint32_t> download_bits() const;
  std::vector<uint32_t> download_coarse_bits() const;
  // The device's sum of v over all cells from the last refresh (the threshold is min(cap, sum / cells)).
  float download_thickness_sum() const;
  size_t word_count() const { return forced_.size(); }
  size_t coarse_word_count() const { return coarse_words_; }

 private:
  size_t cell_index(uint32_t x, uint32_t y, uint32_t z) const {
    return (size_t(z) * resolution_ + y) * resolution_ + x;
  }

  gpu::Primitives primitives_;
  gpu::KernelRef<shaders::OccupancyCellPush> seed_, decay_;
  gpu::KernelRef<shaders::OccupancyThresholdPush> threshold_;
  gpu::KernelRef<shaders::OccupancyCoarsePush> coarse_;
  gpu::KernelRef<shaders::OccupancyScatterPush> scatter_;
  uint32_t resolution_, coarse_block_;
  size_t coarse_words_;
  std::vector<uint32_t> forced_, seen_, newly_seen_;
  bool seed_pending_ = false;
  gpu::Buffer bits_buffer_, coarse_buffer_, forced_buffer_, seen_buffer_, newly_seen_buffer_;
  gpu::Buffer thickness_buffer_, sum_buffer_, reduce_scratch_, scatter_args_;
};

}  // namespace slaim::render
