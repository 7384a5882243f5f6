#pragma once
// A frame's Gaussian pyramid built and kept on the device, from host images or from buffers an
// application already has on the device, and the loss pixels drawn from it on the device, so
// that tracking and mapping phases read their frames without the host (paper Sec. 3.3;
// loss::build_pyramid and loss::sample_patches_on_counter are the host references). A keyframe
// keeps a copy of its frame's pyramid here (record_copy), so mapping draws its pixels on the
// device too.
#include <cstdint>
#include <memory>
#include <vector>

#include "slaim/frame.hpp"
#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/kernel.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/loss/pyramid.hpp"
#include "slaim/shaders/frames.h"

namespace slaim::loss {

enum class ColourLayout : uint32_t { rgb8 = SLAIM_COLOUR_RGB8, rgba8 = SLAIM_COLOUR_RGBA8 };
enum class DepthLayout : uint32_t { float32_metres = SLAIM_DEPTH_FLOAT32, uint16 = SLAIM_DEPTH_UINT16 };

uint32_t bytes_per_pixel(ColourLayout layout);
uint32_t bytes_per_pixel(DepthLayout layout);
// Bytes from an image's first pixel to the end of its last row (row_pitch 0: tightly packed).
VkDeviceSize image_bytes(uint32_t width, uint32_t height, uint32_t row_pitch, uint32_t pixel_bytes);

// Where a frame's images lie on the device. Rows are top to bottom, pixels left to right, each
// row `row_pitch` bytes after the previous one (0: tightly packed). Colour is 8 bits per
// channel, R first (alpha ignored); depth is float32 metres or uint16 in units of depth_scale
// metres (5000 units per metre: depth_scale 0.0002), 0 where invalid. The ranges cover the
// images; offsets need no alignment (the kernels address bytes).
struct DeviceImages {
  gpu::BufferRange colour;
  ColourLayout colour_layout = ColourLayout::rgba8;
  uint32_t colour_row_pitch = 0;
  gpu::BufferRange depth;
  DepthLayout depth_layout = DepthLayout::float32_metres;
  uint32_t depth_row_pitch = 0;
  float depth_scale = 1.0f;
};

// One loss-pixel draw of record_sample_patches: `patches` pixels at pyramid `level`, at least
// `border` level-0 pixels from the edges, from the generator at (seed, phase), as rays of `slot`,
// in tiles of `tile` x `tile` adjacent pixels that share their rays (loss::TileLayout; patches
// a multiple of tile^2).
struct PatchDraw {
  uint32_t level = 0;
  uint32_t patches = 0;
  uint32_t border = 0;
  uint32_t seed = 0;
  uint32_t phase = 0;
  uint32_t slot = 0;
  uint32_t tile = 1;
};

class DevicePyramid {
 public:
  DevicePyramid(gpu::Context& context, uint32_t width, uint32_t height, uint32_t max_level);
  // A host frame's pyramid, built in a submission of its own that has finished on return.
  static std::unique_ptr<DevicePyramid> built(gpu::Context& context, const Frame& frame, uint32_t max_level);

  uint32_t width(uint32_t level = 0) const { return widths_.at(level); }
  uint32_t height(uint32_t level = 0) const { return heights_.at(level); }
  uint32_t max_level() const { return static_cast<uint32_t>(widths_.size() - 1); }
  // Level l as vec4 (r, g, b in 0..1, depth in metres, 0 invalid) per pixel, row-major.
  gpu::BufferRange level(uint32_t level) const;

  // Records the build from images on the device (the application's buffers, adopted with
  // gpu::Buffer::adopted) or from a host frame, uploaded at this point of the recording. Also
  // counts the level-0 pixels with valid depth (valid_depth_pixels()).
  void record_build(gpu::Recorder& recorder, const DeviceImages& images);
  void record_build(gpu::Recorder& recorder, const Frame& frame);
  // Throws std::invalid_argument, as record_build would, for images the build cannot read;
  // records nothing, so a build recorded later into a longer recording cannot fail there.
  void check_build(const DeviceImages& images) const;

  // Records a copy of another pyramid of the same size and levels, built or copied before it in
  // the recording (valid_depth_pixels() included).
  void record_copy(gpu::Recorder& recorder, const DevicePyramid& source);

  // After the recorded build has run.
  uint32_t valid_depth_pixels() const;
  std::vector<ImageLevel> download() const;
  ImageLevel download_level(uint32_t level) const;
  // Device bytes the levels take.
  VkDeviceSize bytes() const { return levels_.size(); }

  // Records a draw of loss pixels into `requests` (vec4 per ray: the tiles' rays, tile by
  // tile), `multiplicity` (uint per ray: the patch-major positions that use it), `targets` (vec4
  // per patch) and `counts` (uint valid-depth patches, uint valid-depth positions, accumulated:
  // zero them first), after a recorded build. The draw's tiles follow the `first_patch`
  // patches (whole tiles of the same layout) that other draws of the batch write into the same
  // buffers.
  void record_sample_patches(gpu::Recorder& recorder, const PatchDraw& draw, gpu::BufferRange requests,
                             gpu::BufferRange multiplicity, gpu::BufferRange targets, gpu::BufferRange counts,
                             uint32_t first_patch = 0) const;

 private:
  void record_levels(gpu::Recorder& recorder);

  gpu::Context& context_;
  gpu::KernelRef<shaders::FrameDecodePush> decode_;
  gpu::KernelRef<shaders::PyramidReducePush> reduce_;
  gpu::KernelRef<shaders::PatchSamplePush> sample_;
  std::vector<uint32_t> widths_, heights_;
  std::vector<VkDeviceSize> offsets_;  // of each level in levels_
  gpu::Buffer levels_, valid_depth_;
  gpu::Buffer host_colour_, host_depth_;  // made by the first build from a host frame
};

}  // namespace slaim::loss
