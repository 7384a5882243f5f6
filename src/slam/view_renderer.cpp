#include "slaim/slam/view_renderer.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace slaim::slam {
namespace {

render::RenderOptions view_render_options(render::RenderOptions options, const ViewOptions& view) {
  // A view has no measured depth to band around: rays march over every occupied cell.
  options.depth_band = 0.0f;
  options.depth_band_behind = 0.0f;
  options.max_samples_per_ray = view.max_samples_per_ray;
  return options;
}

loss::LossOptions view_loss_options(loss::LossOptions options) {
  // The forward pass also computes losses against the batch's targets; views have none, so
  // the termination target (the costliest part of that work) is switched off.
  options.target = loss::TerminationTarget::None;
  return options;
}

const ViewOptions& validated(const ViewOptions& options) {
  if (options.rays_per_batch == 0) throw std::invalid_argument("view rays_per_batch must be at least 1");
  if (options.max_samples_per_ray == 0) throw std::invalid_argument("view max_samples_per_ray must be at least 1");
  if (!(options.depth_opacity_threshold >= 0.0f && options.depth_opacity_threshold <= 1.0f))
    throw std::invalid_argument("view depth_opacity_threshold must lie in [0, 1], got " +
                                std::to_string(options.depth_opacity_threshold));
  return options;
}

}  // namespace

Intrinsics scale_intrinsics(const Intrinsics& intrinsics, double factor) {
  if (!(factor > 0) || !std::isfinite(factor))
    throw std::invalid_argument("intrinsics scale factor must be positive, got " + std::to_string(factor));
  if (intrinsics.width == 0 || intrinsics.height == 0) throw std::invalid_argument("cannot scale intrinsics of an empty image");
  Intrinsics scaled = intrinsics;
  scaled.width = std::max<uint32_t>(1, static_cast<uint32_t>(std::lround(intrinsics.width * factor)));
  scaled.height = std::max<uint32_t>(1, static_cast<uint32_t>(std::lround(intrinsics.height * factor)));
  const double sx = double(scaled.width) / intrinsics.width, sy = double(scaled.height) / intrinsics.height;
  scaled.fx = intrinsics.fx * sx;
  scaled.fy = intrinsics.fy * sy;
  // Pixel centres sit at integers, so the image edge is at -0.5 on both scales.
  scaled.cx = (intrinsics.cx + 0.5) * sx - 0.5;
  scaled.cy = (intrinsics.cy + 0.5) * sy - 0.5;
  return scaled;
}

ViewRenderer::ViewRenderer(Map& map, const ViewOptions& options)
    : map_(map),
      options_(validated(options)),
      renderer_(map.context(), view_render_options(map.options().render, options), view_loss_options(map.options().loss),
                map.box(), options.rays_per_batch, 1),
      iteration_(renderer_, map.field()),
      zero_offsets_(map.context(), 6 * sizeof(float), "view pose offsets") {
  zero_offsets_.upload(std::vector<float>(6, 0.0f));
}

loss::ImageLevel ViewRenderer::render(const Eigen::Isometry3d& camera_to_world, const Intrinsics& intrinsics) {
  gpu::Recorder& recorder = map_.recorder();
  if (recorder.recording()) throw std::logic_error("the map's recorder is recording; a view cannot be rendered now");
  return render(camera_to_world, intrinsics, [&recorder](const std::function<void(gpu::Recorder&)>& record, bool) {
    recorder.begin();
    record(recorder);
    recorder.submit_and_wait();
  });
}

loss::ImageLevel ViewRenderer::render(const Eigen::Isometry3d& camera_to_world, const Intrinsics& intrinsics,
                                      const BatchSubmitter& submit) {
  if (intrinsics.width == 0 || intrinsics.height == 0) throw std::invalid_argument("cannot render a view of 0 pixels");
  const size_t pixels = size_t(intrinsics.width) * intrinsics.height;
  loss::ImageLevel view;
  view.width = intrinsics.width;
  view.height = intrinsics.height;
  view.rgb.assign(pixels * 3, 0.0f);
  view.depth.assign(pixels, 0.0f);
  opacity_.assign(pixels, 0.0f);
  renderer_.set_base_pose(0, camera_to_world);

  const uint32_t slot_bits = 0;
  float slot_float;
  std::memcpy(&slot_float, &slot_bits, sizeof(slot_float));
  for (size_t first = 0; first < pixels; first += options_.rays_per_batch) {
    const uint32_t count = static_cast<uint32_t>(std::min<size_t>(options_.rays_per_batch, pixels - first));
    loss::PatchBatch batch;
    batch.level = 0;
    batch.side = 1;
    batch.requests.reserve(size_t(count) * 4);
    for (uint32_t i = 0; i < count; ++i) {
      const size_t pixel = first + i;
      const float u = float(pixel % intrinsics.width), v = float(pixel / intrinsics.width);
      batch.requests.insert(batch.requests.end(), {u, v, slot_float, 0.0f});
    }
    batch.targets.assign(size_t(count) * 4, 0.0f);
    batch.slot_ranges.push_back({0u, count});
    submit(
        [&](gpu::Recorder& recorder) {
          renderer_.set_batch(recorder, batch, intrinsics);
          iteration_.record_forward(recorder, zero_offsets_, map_.occupancy());
        },
        first + count == pixels);

    const std::vector<float> colour = renderer_.ray_colour_buffer().download<float>(0, size_t(count) * 4);
    const std::vector<float> cells = renderer_.depth_cell_buffer().download<float>(0, size_t(count) * 4);
    for (uint32_t i = 0; i < count; ++i) {
      const size_t pixel = first + i;
      const float opacity = colour[4 * i + 3];
      for (int c = 0; c < 3; ++c) view.rgb[3 * pixel + c] = colour[4 * i + c];
      opacity_[pixel] = opacity;
      if (opacity >= options_.depth_opacity_threshold && opacity > 0.0f) view.depth[pixel] = cells[4 * i] / opacity;
    }
  }
  return view;
}

}  // namespace slaim::slam
