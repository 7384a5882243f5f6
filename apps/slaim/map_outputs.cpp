#include "map_outputs.hpp"

#include <cstdio>
#include <string>

#include "slaim/eval/cull.hpp"
#include "slaim/gpu/limits.hpp"
#include "slaim/eval/marching_cubes.hpp"
#include "slaim/slam/field_query.hpp"

namespace slaim::app {

Mesh extract_mesh(slam::Map& map, const Intrinsics& intrinsics, double voxel_size, ProgressLine& progress) {
  slam::FieldQuery query(map);
  const auto& box = map.box();
  const Eigen::AlignedBox3f bounds(box.minimum.cast<float>(), box.maximum.cast<float>());
  const Eigen::Vector3i resolution = eval::density_grid_resolution(bounds, static_cast<float>(voxel_size));
  char stage[160];
  std::snprintf(stage, sizeof(stage), "mesh (voxel %.3g m, %dx%dx%d samples):", voxel_size, resolution.x(),
                resolution.y(), resolution.z());
  const size_t total = size_t(resolution.x()) * size_t(resolution.y()) * size_t(resolution.z());
  // The densities, and marching cubes' edge table about as large again.
  char voxel_text[64];
  std::snprintf(voxel_text, sizeof(voxel_text), "%.3g m", voxel_size);
  gpu::check_host_demand(uint64_t(total) * 8, std::string("the mesh's density grid at a voxel size of ") + voxel_text +
                                                  " (output.mesh_voxel_size, or slaim mesh --voxel-size)");
  size_t sampled = 0;
  progress.show(std::string(stage) + " density 0 %");
  eval::DensityGrid grid = eval::sample_density_grid(
      bounds, resolution, [&](const std::vector<Eigen::Vector3f>& points, std::vector<float>& values) {
        query.density(points, values);
        sampled += points.size();
        progress.show(std::string(stage) + " density " + std::to_string(100 * sampled / total) + " %");
      });
  progress.show(std::string(stage) + " marching cubes");
  Mesh mesh = eval::marching_cubes(grid, query.surface_density());
  if (mesh.empty()) {
    progress.finish();
    return mesh;
  }
  progress.show(std::string(stage) + " culling " + std::to_string(mesh.faces.size()) + " faces to " +
                std::to_string(map.keyframes().size()) + " keyframes");
  // A keyframe without its images (released, or restored from a checkpoint) culls by its
  // frustum alone: cull_mesh skips the occlusion test for views with no depth.
  std::vector<eval::CullView> views;
  for (const auto& k : map.keyframes())
    views.push_back({k.pose, k.optimised() ? k.pyramid->download_level(0).depth : std::vector<float>{}});
  eval::CullOptions cull;
  cull.occlusion_tolerance = 0.05;
  mesh = eval::cull_mesh(mesh, views, map.keyframes().empty() ? Intrinsics{} : intrinsics, cull);
  if (!mesh.empty()) {
    progress.show(std::string(stage) + " colouring " + std::to_string(mesh.vertices.size()) + " vertices");
    eval::colour_vertices(mesh, [&](const std::vector<Eigen::Vector3f>& points, std::vector<Eigen::Vector3f>& colours) {
      query.colour(points, colours);
    });
  }
  progress.show(std::string(stage) + " " + std::to_string(mesh.faces.size()) + " faces");
  progress.finish();
  return mesh;
}

io::Trajectory to_trajectory(const std::vector<slam::TrajectoryPose>& poses) {
  io::Trajectory trajectory;
  for (const auto& p : poses) trajectory.push_back({p.timestamp, p.pose});
  return trajectory;
}

std::vector<size_t> keyframe_indices(const std::vector<slam::TrajectoryPose>& poses) {
  std::vector<size_t> indices;
  for (size_t i = 0; i < poses.size(); ++i)
    if (poses[i].keyframe) indices.push_back(i);
  return indices;
}

}  // namespace slaim::app
