#include "slaim/render/occupancy.hpp"

#include <bit>
#include <cmath>
#include <stdexcept>
#include <string>

#include "slaim/gpu/context.hpp"
#include "slaim/shaders/render.h"

namespace slaim::render {
namespace {
constexpr uint32_t kGroup = 64;

size_t words_for(size_t cells) { return (cells + 31) / 32; }
}  // namespace

std::vector<uint32_t> coarse_occupancy(const std::vector<uint32_t>& fine, uint32_t resolution, uint32_t block) {
  if (block == 0 || resolution % block != 0)
    throw std::invalid_argument("coarse occupancy needs a resolution that is a multiple of the block");
  const uint32_t c = resolution / block;
  std::vector<uint32_t> coarse(words_for(size_t(c) * c * c), 0u);
  for (uint32_t z = 0; z < resolution; ++z)
    for (uint32_t y = 0; y < resolution; ++y)
      for (uint32_t x = 0; x < resolution; ++x) {
        const size_t cell = (size_t(z) * resolution + y) * resolution + x;
        if (!((fine[cell >> 5] >> (cell & 31)) & 1u)) continue;
        const size_t coarse_cell = (size_t(z / block) * c + y / block) * c + x / block;
        coarse[coarse_cell >> 5] |= 1u << (coarse_cell & 31);
      }
  return coarse;
}

OccupancyGrid::OccupancyGrid(gpu::Context& context, uint32_t resolution)
    : primitives_(context),
      seed_(context.kernel<shaders::OccupancyCellPush>({"occupancy_seed", kGroup})),
      decay_(context.kernel<shaders::OccupancyCellPush>({"occupancy_decay", kGroup})),
      threshold_(context.kernel<shaders::OccupancyThresholdPush>({"occupancy_threshold", kGroup})),
      coarse_(context.kernel<shaders::OccupancyCoarsePush>({"occupancy_coarse", kGroup})),
      scatter_(context.kernel<shaders::OccupancyScatterPush>({"occupancy_scatter", kGroup})),
      resolution_(resolution),
      coarse_block_(resolution % kCoarseBlock == 0 ? kCoarseBlock : 0),
      coarse_words_(coarse_block_ ? words_for(size_t(resolution / kCoarseBlock) * (resolution / kCoarseBlock) *
                                              (resolution / kCoarseBlock))
                                  : 1),
      forced_(words_for(size_t(resolution) * resolution * resolution), 0u),
      seen_(forced_.size(), 0u),
      newly_seen_(forced_.size(), 0u) {
  if (resolution == 0) throw std::invalid_argument("occupancy grid resolution must be positive");
  const VkDeviceSize word_bytes = forced_.size() * sizeof(uint32_t);
  bits_buffer_ = gpu::Buffer(context, word_bytes, "occupancy bits");
  coarse_buffer_ = gpu::Buffer(context, std::max<VkDeviceSize>(coarse_words_ * 4, 16), "occupancy coarse bits");
  forced_buffer_ = gpu::Buffer(context, word_bytes, "occupancy forced bits");
  seen_buffer_ = gpu::Buffer(context, word_bytes, "occupancy seen bits");
  newly_seen_buffer_ = gpu::Buffer(context, word_bytes, "occupancy newly seen bits");
  thickness_buffer_ = gpu::Buffer(context, VkDeviceSize(cell_count()) * sizeof(float), "occupancy thickness");
  sum_buffer_ = gpu::Buffer(context, 16, "occupancy thickness sum");
  reduce_scratch_ = gpu::Buffer(context, gpu::Primitives::reduce_scratch_bytes(cell_count()), "occupancy reduce scratch");
  scatter_args_ = gpu::Buffer(context, 16, "occupancy scatter args");
  thickness_buffer_.upload(std::vector<float>(cell_count(), 0.0f));
  upload();
}

void OccupancyGrid::clear() { std::fill(forced_.begin(), forced_.end(), 0u); }
void OccupancyGrid::fill() { std::fill(forced_.begin(), forced_.end(), ~0u); }

void OccupancyGrid::mark_cell(uint32_t x, uint32_t y, uint32_t z) {
  const size_t cell = cell_index(x, y, z);
  forced_[cell >> 5] |= 1u << (cell & 31);
}

bool OccupancyGrid::occupied(uint32_t x, uint32_t y, uint32_t z) const {
  const size_t cell = cell_index(x, y, z);
  return (forced_[cell >> 5] >> (cell & 31)) & 1u;
}

bool OccupancyGrid::seen(uint32_t x, uint32_t y, uint32_t z) const {
  const size_t cell = cell_index(x, y, z);
  return (seen_[cell >> 5] >> (cell & 31)) & 1u;
}

size_t OccupancyGrid::occupied_count() const {
  size_t n = 0;
  for (uint32_t word : forced_) n += std::popcount(word);
  return n;
}

void OccupancyGrid::mark_depth(const Frame& frame, const Eigen::Isometry3d& camera_to_world, const SceneBox& box,
                               uint32_t dilation_cells, uint32_t pixel_stride) {
  const Intrinsics& k = frame.intrinsics;
  int r = static_cast<int>(resolution_), dilation = static_cast<int>(dilation_cells);
  for (uint32_t v = 0; v < k.height; v += pixel_stride) {
    for (uint32_t u = 0; u < k.width; u += pixel_stride) {
      float z = frame.depth[size_t(v) * k.width + u];
      if (!(z > 0)) continue;
      Eigen::Vector3d camera((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
      Eigen::Vector3d unit = box.to_unit(camera_to_world * camera) * r;
      int cx = int(std::floor(unit.x())), cy = int(std::floor(unit.y())), cz = int(std::floor(unit.z()));
      for (int dz = -dilation; dz <= dilation; ++dz)
        for (int dy = -dilation; dy <= dilation; ++dy)
          for (int dx = -dilation; dx <= dilation; ++dx) {
            int x = cx + dx, y = cy + dy, w = cz + dz;
            if (x >= 0 && y >= 0 && w >= 0 && x < r && y < r && w < r) mark_cell(x, y, w);
          }
    }
  }
}

void OccupancyGrid::mark_frustum(const Intrinsics& k, const Eigen::Isometry3d& camera_to_world, const SceneBox& box,
                                 float z_near, float z_far) {
  const Eigen::Isometry3d world_to_camera = camera_to_world.inverse();
  const double cell = box.side() / resolution_;
  const double radius = 0.5 * std::sqrt(3.0) * cell;  // a cell counts when its bounding sphere reaches in
  const Eigen::Matrix3d rotation = world_to_camera.linear();
  for (uint32_t z = 0; z < resolution_; ++z)
    for (uint32_t y = 0; y < resolution_; ++y)
      for (uint32_t x = 0; x < resolution_; ++x) {
        const size_t index = cell_index(x, y, z);
        if ((seen_[index >> 5] >> (index & 31)) & 1u) continue;
        const Eigen::Vector3d world = box.minimum + (Eigen::Vector3d(x, y, z) + Eigen::Vector3d::Constant(0.5)) * cell;
        const Eigen::Vector3d c = rotation * world + world_to_camera.translation();
        if (c.z() + radius < z_near || c.z() - radius > z_far) continue;
        const double depth = std::max(c.z(), 1e-9);
        // The sphere projects into the image when its centre lies within the image grown by its radius.
        const double grow_u = k.fx * radius / depth, grow_v = k.fy * radius / depth;
        if (c.z() <= radius) {
          // Straddles the camera plane: keep it when it is in front of the camera at all.
        } else {
          const double u = k.fx * c.x() / c.z() + k.cx, v = k.fy * c.y() / c.z() + k.cy;
          if (u < -0.5 - grow_u || u > k.width - 0.5 + grow_u || v < -0.5 - grow_v || v > k.height - 0.5 + grow_v)
            continue;
        }
        seen_[index >> 5] |= 1u << (index & 31);
        newly_seen_[index >> 5] |= 1u << (index & 31);
        seed_pending_ = true;
      }
}

void OccupancyGrid::mark_all_seen() {
  for (size_t w = 0; w < seen_.size(); ++w) {
    newly_seen_[w] |= ~seen_[w];
    seen_[w] = ~0u;
  }
  seed_pending_ = true;
}

void OccupancyGrid::restore_host_bits(const std::vector<uint32_t>& forced, const std::vector<uint32_t>& seen) {
  if (forced.size() != forced_.size() || seen.size() != seen_.size())
    throw std::invalid_argument("occupancy bits of " + std::to_string(forced.size()) + " and " + std::to_string(seen.size()) +
                                " words; " + std::to_string(forced_.size()) + " expected for resolution " +
                                std::to_string(resolution_));
  forced_ = forced;
  seen_ = seen;
  std::fill(newly_seen_.begin(), newly_seen_.end(), 0u);
  seed_pending_ = false;
}

void OccupancyGrid::upload() {
  forced_buffer_.upload(forced_);
  bits_buffer_.upload(forced_);
  seen_buffer_.upload(seen_);
  if (coarse_block_) coarse_buffer_.upload(coarse_occupancy(forced_, resolution_, coarse_block_));
  if (seed_pending_) newly_seen_buffer_.upload(newly_seen_);
}

void OccupancyGrid::record_refresh(gpu::Recorder& recorder, const OccupancyUpdate& settings) {
  if (seed_pending_) {
    recorder.dispatch_items(seed_, {thickness_buffer_, newly_seen_buffer_},
                            shaders::OccupancyCellPush{cell_count(), settings.seed}, cell_count());
    std::fill(newly_seen_.begin(), newly_seen_.end(), 0u);
    seed_pending_ = false;
  }
  primitives_.reduce_sum(recorder, thickness_buffer_, cell_count(), sum_buffer_.range(0, 4), reduce_scratch_);
  const uint32_t words = static_cast<uint32_t>(forced_.size());
  recorder.dispatch_items(threshold_, {thickness_buffer_, sum_buffer_, forced_buffer_, seen_buffer_, bits_buffer_},
                          shaders::OccupancyThresholdPush{words, 1.0f / float(cell_count()), settings.threshold_cap},
                          words);
  if (coarse_block_) {
    recorder.dispatch_items(coarse_, {bits_buffer_, coarse_buffer_},
                            shaders::OccupancyCoarsePush{resolution_, coarse_block_, uint32_t(coarse_words_)},
                            coarse_words_);
  }
}

void OccupancyGrid::record_update(gpu::Recorder& recorder, gpu::BufferRange samples, gpu::BufferRange density,
                                  gpu::BufferRange sample_dt, gpu::BufferRange sample_count,
                                  const OccupancyUpdate& settings) {
  recorder.dispatch_items(decay_, {thickness_buffer_}, shaders::OccupancyCellPush{cell_count(), settings.decay},
                          cell_count());
  primitives_.dispatch_args(recorder, sample_count, 0, kGroup, scatter_args_);
  recorder.dispatch_indirect(scatter_, {samples, density, sample_dt, sample_count, thickness_buffer_},
                             shaders::OccupancyScatterPush{resolution_}, scatter_args_);
  record_refresh(recorder, settings);
}

std::vector<float> OccupancyGrid::download_thickness() const { return thickness_buffer_.download<float>(0, cell_count()); }

void OccupancyGrid::upload_thickness(const std::vector<float>& thickness) {
  if (thickness.size() != cell_count())
    throw std::invalid_argument("occupancy thickness holds " + std::to_string(thickness.size()) + " cells; " +
                                std::to_string(cell_count()) + " expected");
  thickness_buffer_.upload(thickness);
}

std::vector<uint32_t> OccupancyGrid::download_bits() const { return bits_buffer_.download<uint32_t>(0, forced_.size()); }

float OccupancyGrid::download_thickness_sum() const { return sum_buffer_.download<float>(0, 1)[0]; }

std::vector<uint32_t> OccupancyGrid::download_coarse_bits() const {
  return coarse_buffer_.download<uint32_t>(0, coarse_words_);
}

}  // namespace slaim::render
