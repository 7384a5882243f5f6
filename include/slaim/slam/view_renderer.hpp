#pragma once
// Whole images of the mapped field seen from any camera (views for the run's outputs and for
// checking the map against its input frames), without touching the map's training state.
#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <span>

#include "slaim/loss/pyramid.hpp"
#include "slaim/slam/map.hpp"

namespace slaim::slam {

struct ViewOptions {
  // Rays per submission and the sample cap per ray; their product sizes the renderer's buffers
  // (84 bytes a sample; a view keeps no field activations), so 2048 x 512 takes 88 MB. Batches
  // of 2048 rays rendered two 624x464 TUM views in 12.3-12.6 s on lavapipe against 14.4-14.9 s
  // at 256 rays; 4096 gained nothing more.
  uint32_t rays_per_batch = 2048;
  uint32_t max_samples_per_ray = 512;
  // Pixels whose opacity stays below this get depth 0 (no surface).
  float depth_opacity_threshold = 0.5f;
};

// The camera of an image resized by `factor` (both sides rounded, at least one pixel); the
// focal lengths and principal point follow the exact per-axis ratio of the new sides, with
// pixel centres at integers as in OpenCV.
Intrinsics scale_intrinsics(const Intrinsics& intrinsics, double factor);

class ViewRenderer {
 public:
  // Its own renderer (the map's render options with the larger sample cap) and field iteration on the map's field; it records into the map's recorder.
  explicit ViewRenderer(Map& map, const ViewOptions& options = {});
  // The same with a march of its own: `render` in place of the map's render options (its
  // grid_resolution must be the map's, whose occupancy it walks).
  ViewRenderer(Map& map, const ViewOptions& options, const render::RenderOptions& render);

  const ViewOptions& options() const { return options_; }
  const render::RenderOptions& render_options() const { return renderer_.render_options(); }

  // Every pixel's ray through the map's occupancy: colour 0..1 composited over black and
  // depth in metres, the expected termination depth of the ray's opaque part (the weighted
  // depth sum over the opacity), 0 where the opacity is below the threshold.
  // `measured_depth` (row-major metres, 0 = none; empty: none at all) has the pixels that carry
  // one march as the map's training rays do around it: the map as mapping sees it, where a
  // pixel without one shows what it holds along the whole ray.
  loss::ImageLevel render(const Eigen::Isometry3d& camera_to_world, const Intrinsics& intrinsics,
                          std::span<const float> measured_depth = {});

  // How one batch of a view reaches the queue: `record` records the batch into a recorder that
  // is recording (slaim's own command buffer or, through gpu::Recorder::begin(VkCommandBuffer),
  // an application's); the submitter submits that work and returns once it has finished, since
  // the batch's results are read on the host next. `last` marks the view's final batch.
  using BatchSubmitter = std::function<void(const std::function<void(gpu::Recorder&)>& record, bool last)>;
  // The same view, each batch handed to `submit` instead of going through the map's recorder, so
  // that an application records it into its own command buffers and submits them with its own
  // semaphores and fences.
  loss::ImageLevel render(const Eigen::Isometry3d& camera_to_world, const Intrinsics& intrinsics,
                          const BatchSubmitter& submit, std::span<const float> measured_depth = {});

  // Per-pixel opacity of the last render (row-major), for diagnostics.
  const std::vector<float>& last_opacity() const { return opacity_; }

 private:
  Map& map_;
  ViewOptions options_;
  render::Renderer renderer_;
  render::FieldIteration iteration_;
  gpu::Buffer zero_offsets_;
  std::vector<float> opacity_;
};

}  // namespace slaim::slam
