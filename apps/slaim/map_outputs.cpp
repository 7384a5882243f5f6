#include "map_outputs.hpp"

#include "slaim/eval/cull.hpp"
#include "slaim/eval/marching_cubes.hpp"
#include "slaim/slam/field_query.hpp"

namespace slaim::app {

Mesh extract_mesh(slam::Map& map, const Intrinsics& intrinsics, double voxel_size) {
  slam::FieldQuery query(map);
  const auto& box = map.box();
  const Eigen::AlignedBox3f bounds(box.minimum.cast<float>(), box.maximum.cast<float>());
  eval::DensityGrid grid = eval::sample_density_grid(
      bounds, static_cast<float>(voxel_size),
      [&](const std::vector<Eigen::Vector3f>& points, std::vector<float>& values) { query.density(points, values); });
  Mesh mesh = eval::marching_cubes(grid, query.surface_density());
  if (mesh.empty()) return mesh;
  // A keyframe without its images (released, or restored from a checkpoint) culls by its
  // frustum alone: cull_mesh skips the occlusion test for views with no depth.
  std::vector<eval::CullView> views;
  for (const auto& k : map.keyframes())
    views.push_back({k.pose, k.optimised() ? k.pyramid[0].depth : std::vector<float>{}});
  eval::CullOptions cull;
  cull.occlusion_tolerance = 0.05;
  mesh = eval::cull_mesh(mesh, views, map.keyframes().empty() ? Intrinsics{} : intrinsics, cull);
  if (!mesh.empty())
    eval::colour_vertices(mesh, [&](const std::vector<Eigen::Vector3f>& points, std::vector<Eigen::Vector3f>& colours) {
      query.colour(points, colours);
    });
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
