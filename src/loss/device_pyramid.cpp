#include "slaim/loss/device_pyramid.hpp"

#include <stdexcept>
#include <string>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/primitives.hpp"

namespace slaim::loss {
namespace {
constexpr uint32_t kGroup = 64;

// A range bound where the device allows (its offset rounded down to the storage-buffer
// alignment), and the image's first byte within it.
struct AlignedImage {
  gpu::BufferRange range;
  uint32_t first_byte = 0;
};

AlignedImage aligned_image(const gpu::Context& context, gpu::BufferRange image, uint64_t span, const char* what) {
  if (!image.buffer) throw std::invalid_argument(std::string("device frame: no ") + what + " buffer");
  if (span > image.size)
    throw std::invalid_argument(std::string("device frame: the ") + what + " range holds " + std::to_string(image.size) +
                                " bytes; the image needs " + std::to_string(span));
  const uint64_t alignment = std::max<uint64_t>(context.caps().min_storage_buffer_offset_alignment, 4);
  const VkDeviceSize start = image.offset / alignment * alignment;
  // Whole words: the last one may reach past the image (never past the buffer).
  const VkDeviceSize end = std::min<VkDeviceSize>(image.buffer->size(), (image.offset + span + 3) / 4 * 4);
  return {image.buffer->range(start, end - start), static_cast<uint32_t>(image.offset - start)};
}
}  // namespace

uint32_t bytes_per_pixel(ColourLayout layout) { return layout == ColourLayout::rgba8 ? 4u : 3u; }
uint32_t bytes_per_pixel(DepthLayout layout) { return layout == DepthLayout::uint16 ? 2u : 4u; }

VkDeviceSize image_bytes(uint32_t width, uint32_t height, uint32_t row_pitch, uint32_t pixel_bytes) {
  const VkDeviceSize row = VkDeviceSize(width) * pixel_bytes;
  return height == 0 ? 0 : VkDeviceSize(row_pitch ? row_pitch : row) * (height - 1) + row;
}

DevicePyramid::DevicePyramid(gpu::Context& context, uint32_t width, uint32_t height, uint32_t max_level)
    : context_(context),
      decode_(context.kernel<shaders::FrameDecodePush>({"frame_decode", kGroup})),
      reduce_(context.kernel<shaders::PyramidReducePush>({"pyramid_reduce", kGroup})),
      sample_(context.kernel<shaders::PatchSamplePush>({"patch_sample", kGroup})) {
  if (width == 0 || height == 0) throw std::invalid_argument("a frame pyramid needs a non-empty image");
  VkDeviceSize bytes = 0;
  uint32_t w = width, h = height;
  for (uint32_t l = 0; l <= max_level; ++l) {
    widths_.push_back(w);
    heights_.push_back(h);
    offsets_.push_back(bytes);
    bytes += gpu::align_binding(VkDeviceSize(w) * h * 16);
    w = (w + 1) / 2;
    h = (h + 1) / 2;
  }
  levels_ = gpu::Buffer(context, bytes, "frame pyramid");
  // Read by the host after every frame's build: in memory it maps, so the read is no transfer.
  valid_depth_ = gpu::Buffer(context, 16, "frame valid depth", gpu::MemoryUsage::HostReadback);
}

std::unique_ptr<DevicePyramid> DevicePyramid::built(gpu::Context& context, const Frame& frame, uint32_t max_level) {
  auto pyramid = std::make_unique<DevicePyramid>(context, frame.intrinsics.width, frame.intrinsics.height, max_level);
  gpu::Recorder recorder(context);
  recorder.begin();
  pyramid->record_build(recorder, frame);
  recorder.submit_and_wait();
  return pyramid;
}

gpu::BufferRange DevicePyramid::level(uint32_t level) const {
  return levels_.range(offsets_.at(level), VkDeviceSize(widths_[level]) * heights_[level] * 16);
}

namespace {
// A device frame's images as the decode reads them; throws std::invalid_argument for images it
// cannot read.
struct DecodeSetup {
  uint32_t colour_pitch = 0, depth_pitch = 0;
  AlignedImage colour, depth;
};

DecodeSetup decode_setup(const gpu::Context& context, uint32_t w, uint32_t h, const DeviceImages& images) {
  DecodeSetup setup;
  setup.colour_pitch = images.colour_row_pitch ? images.colour_row_pitch : w * bytes_per_pixel(images.colour_layout);
  setup.depth_pitch = images.depth_row_pitch ? images.depth_row_pitch : w * bytes_per_pixel(images.depth_layout);
  if (setup.colour_pitch < w * bytes_per_pixel(images.colour_layout) ||
      setup.depth_pitch < w * bytes_per_pixel(images.depth_layout))
    throw std::invalid_argument("device frame: a row pitch is shorter than a row of " + std::to_string(w) + " pixels");
  if (images.depth_layout == DepthLayout::uint16 && !(images.depth_scale > 0))
    throw std::invalid_argument("device frame: uint16 depth needs a positive depth_scale (metres per unit)");
  setup.colour = aligned_image(context, images.colour,
                               image_bytes(w, h, setup.colour_pitch, bytes_per_pixel(images.colour_layout)), "colour");
  setup.depth = aligned_image(context, images.depth,
                              image_bytes(w, h, setup.depth_pitch, bytes_per_pixel(images.depth_layout)), "depth");
  if (images.depth_layout == DepthLayout::uint16 ? setup.depth.first_byte % 2 || setup.depth_pitch % 2
                                                 : setup.depth.first_byte % 4 || setup.depth_pitch % 4)
    throw std::invalid_argument("device frame: depth offset and row pitch must be multiples of its pixel size");
  return setup;
}
}  // namespace

void DevicePyramid::check_build(const DeviceImages& images) const { decode_setup(context_, widths_[0], heights_[0], images); }

void DevicePyramid::record_build(gpu::Recorder& recorder, const DeviceImages& images) {
  const uint32_t w = widths_[0], h = heights_[0];
  const DecodeSetup setup = decode_setup(context_, w, h, images);
  recorder.fill(valid_depth_.range(0, 4), 0u);
  shaders::FrameDecodePush push{w,
                                h,
                                static_cast<uint32_t>(images.colour_layout),
                                setup.colour.first_byte,
                                setup.colour_pitch,
                                static_cast<uint32_t>(images.depth_layout),
                                setup.depth.first_byte,
                                setup.depth_pitch,
                                images.depth_scale};
  recorder.dispatch_items(decode_, {setup.colour.range, setup.depth.range, level(0), valid_depth_.range(0, 4)}, push,
                          uint64_t(w) * h);
  record_levels(recorder);
}

void DevicePyramid::record_build(gpu::Recorder& recorder, const Frame& frame) {
  const uint64_t pixels = uint64_t(widths_[0]) * heights_[0];
  if (frame.intrinsics.width != widths_[0] || frame.intrinsics.height != heights_[0] || frame.rgb.size() != pixels * 3 ||
      frame.depth.size() != pixels)
    throw std::invalid_argument("frame " + std::to_string(frame.index) + " (" + frame.rgb_path + ") is not " +
                                std::to_string(widths_[0]) + "x" + std::to_string(heights_[0]) +
                                " with colour and depth of that size");
  if (!host_colour_) {
    host_colour_ = gpu::Buffer(context_, (pixels * 3 + 3) / 4 * 4, "frame colour");
    host_depth_ = gpu::Buffer(context_, pixels * 4, "frame depth");
  }
  recorder.upload(host_colour_.range(0, frame.rgb.size()), frame.rgb.data(), frame.rgb.size());
  recorder.upload(host_depth_, frame.depth);
  DeviceImages images;
  images.colour = host_colour_.range();
  images.colour_layout = ColourLayout::rgb8;
  images.depth = host_depth_.range();
  images.depth_layout = DepthLayout::float32_metres;
  record_build(recorder, images);
}

void DevicePyramid::record_levels(gpu::Recorder& recorder) {
  for (uint32_t l = 1; l <= max_level(); ++l) {
    shaders::PyramidReducePush push{widths_[l - 1], heights_[l - 1], widths_[l], heights_[l]};
    recorder.dispatch_items(reduce_, {level(l - 1), level(l)}, push, uint64_t(widths_[l]) * heights_[l]);
  }
}

void DevicePyramid::record_copy(gpu::Recorder& recorder, const DevicePyramid& source) {
  if (source.widths_ != widths_ || source.heights_ != heights_)
    throw std::invalid_argument("pyramid copy from " + std::to_string(source.width()) + "x" + std::to_string(source.height()) +
                                " with " + std::to_string(source.max_level() + 1) + " levels into " +
                                std::to_string(width()) + "x" + std::to_string(height()) + " with " +
                                std::to_string(max_level() + 1));
  recorder.copy(source.levels_.range(), levels_.range());
  recorder.copy(source.valid_depth_.range(0, 4), valid_depth_.range(0, 4));
}

uint32_t DevicePyramid::valid_depth_pixels() const { return valid_depth_.download<uint32_t>(0, 1)[0]; }

namespace {
// A level's vec4 texels (r, g, b, depth) as a host image.
ImageLevel image_of_texels(const float* texels, uint32_t width, uint32_t height) {
  const size_t pixels = size_t(width) * height;
  ImageLevel out;
  out.width = width;
  out.height = height;
  out.rgb.resize(pixels * 3);
  out.depth.resize(pixels);
  for (size_t i = 0; i < pixels; ++i) {
    for (int c = 0; c < 3; ++c) out.rgb[3 * i + c] = texels[4 * i + c];
    out.depth[i] = texels[4 * i + 3];
  }
  return out;
}
}  // namespace

std::vector<ImageLevel> DevicePyramid::download() const {
  // One transfer for every level.
  const std::vector<float> all = levels_.download<float>();
  std::vector<ImageLevel> pyramid;
  for (uint32_t l = 0; l <= max_level(); ++l)
    pyramid.push_back(image_of_texels(all.data() + offsets_[l] / 4, widths_[l], heights_[l]));
  return pyramid;
}

ImageLevel DevicePyramid::download_level(uint32_t level) const {
  const size_t pixels = size_t(widths_.at(level)) * heights_[level];
  const std::vector<float> texels = levels_.download<float>(offsets_[level] / 4, pixels * 4);
  return image_of_texels(texels.data(), widths_[level], heights_[level]);
}

void DevicePyramid::record_sample_patches(gpu::Recorder& recorder, const PatchDraw& draw, gpu::BufferRange requests,
                                          gpu::BufferRange multiplicity, gpu::BufferRange targets,
                                          gpu::BufferRange counts, uint32_t first_patch) const {
  if (draw.level > max_level())
    throw std::invalid_argument("patch draw at pyramid level " + std::to_string(draw.level) + " of a pyramid built to " +
                                std::to_string(max_level()));
  const TileLayout layout = tile_layout(draw.level, draw.tile);
  if (draw.patches % layout.patches_per_tile() != 0 || first_patch % layout.patches_per_tile() != 0)
    throw std::invalid_argument("patch draw of " + std::to_string(draw.patches) + " patches after " +
                                std::to_string(first_patch) + " in tiles of " + std::to_string(draw.tile) + " x " +
                                std::to_string(draw.tile) + ": both must be whole tiles");
  const PatchPixelRegion region =
      tile_origin_region(widths_[0], heights_[0], widths_[draw.level], heights_[draw.level], layout, draw.border);
  const uint32_t tiles = draw.patches / layout.patches_per_tile();
  const uint32_t first_tile = first_patch / layout.patches_per_tile();
  const uint32_t x_count = uint32_t(region.x_max - region.x_min + 1), y_count = uint32_t(region.y_max - region.y_min + 1);
  const StratumGrid strata = stratum_grid(layout, tiles, x_count, y_count);
  const uint64_t rays = uint64_t(tiles) * layout.rays_per_tile();
  const uint64_t end_rays = uint64_t(first_tile + tiles) * layout.rays_per_tile();
  const uint64_t end_patch = uint64_t(first_patch) + draw.patches;
  if (end_rays * 16 > requests.size || end_rays * 4 > multiplicity.size || end_patch * 16 > targets.size ||
      counts.size < 8)
    throw std::invalid_argument("patch draw of " + std::to_string(draw.patches) + " patches after " +
                                std::to_string(first_patch) + " at level " + std::to_string(draw.level) +
                                " does not fit its buffers");
  shaders::PatchSamplePush push{tiles,
                                layout.tile,
                                layout.side,
                                layout.ray_side,
                                layout.stride,
                                uint32_t(region.x_min),
                                x_count,
                                uint32_t(region.y_min),
                                y_count,
                                widths_[0],
                                widths_[draw.level],
                                draw.seed,
                                draw.phase,
                                draw.slot,
                                first_tile,
                                strata.cells_x,
                                strata.cells_y};
  recorder.dispatch_items(sample_, {level(0), level(draw.level), requests, targets, counts, multiplicity}, push, rays);
}

}  // namespace slaim::loss
