#include "slaim/slam/view_renderer.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace slaim::slam {
namespace {

// The map's march: a pixel given a measured depth marches as the map's training rays do (band
// or end behind the depth, guided samples); a pixel without one, every occupied cell of its ray.
render::RenderOptions view_render_options(render::RenderOptions options, const ViewOptions& view) {
  options.max_samples_per_ray = view.max_samples_per_ray;
  return options;
}

loss::LossOptions view_loss_options(loss::LossOptions options) {
  // Views record no losses (FieldIteration::record_view), so their loss module needs no
  // termination target.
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

const render::RenderOptions& same_grid(const render::RenderOptions& render, const render::RenderOptions& map) {
  if (render.grid_resolution != map.grid_resolution)
    throw std::invalid_argument("a view's render options walk the map's occupancy grid of " +
                                std::to_string(map.grid_resolution) + " cells a side, not " +
                                std::to_string(render.grid_resolution));
  return render;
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

ViewRenderer::ViewRenderer(Map& map, const ViewOptions& options) : ViewRenderer(map, options, map.options().render) {}

ViewRenderer::ViewRenderer(Map& map, const ViewOptions& options, const render::RenderOptions& render)
    : map_(map),
      options_(validated(options)),
      renderer_(map.context(), view_render_options(same_grid(render, map.options().render), options),
                view_loss_options(map.options().loss), map.box(), options.rays_per_batch, 1),
      iteration_(renderer_, map.field(), field::NeuralField::WorkspaceUse::rendering),
      zero_offsets_(map.context(), 6 * sizeof(float), "view pose offsets") {
  zero_offsets_.upload(std::vector<float>(6, 0.0f));
}

loss::ImageLevel ViewRenderer::render(const Eigen::Isometry3d& camera_to_world, const Intrinsics& intrinsics,
                                      std::span<const float> measured_depth) {
  gpu::Recorder& recorder = map_.recorder();
  if (recorder.recording()) throw std::logic_error("the map's recorder is recording; a view cannot be rendered now");
  return render(
      camera_to_world, intrinsics,
      [&recorder](const std::function<void(gpu::Recorder&)>& record, bool) {
        recorder.set_profile_section("views");
        recorder.begin();
        record(recorder);
        recorder.submit_and_wait();
      },
      measured_depth);
}

loss::ImageLevel ViewRenderer::render(const Eigen::Isometry3d& camera_to_world, const Intrinsics& intrinsics,
                                      const BatchSubmitter& submit, std::span<const float> measured_depth) {
  if (intrinsics.width == 0 || intrinsics.height == 0) throw std::invalid_argument("cannot render a view of 0 pixels");
  const size_t pixels = size_t(intrinsics.width) * intrinsics.height;
  if (!measured_depth.empty() && measured_depth.size() != pixels)
    throw std::invalid_argument("a view of " + std::to_string(pixels) + " pixels was given " +
                                std::to_string(measured_depth.size()) + " measured depths");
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
      const float depth = measured_depth.empty() ? 0.0f : measured_depth[pixel];
      batch.requests.insert(batch.requests.end(), {u, v, slot_float, std::isfinite(depth) && depth > 0 ? depth : 0.0f});
    }
    batch.targets.assign(size_t(count) * 4, 0.0f);
    batch.slot_ranges.push_back({0u, count});
    submit(
        [&](gpu::Recorder& recorder) {
          renderer_.set_batch(recorder, batch, intrinsics);
          iteration_.record_view(recorder, zero_offsets_, map_.occupancy());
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
