#include "slaim/eval/cull.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "slaim/eval/mesh_render.hpp"

namespace slaim::eval {

std::vector<CullView> render_cull_views(const Mesh& occluder, const std::vector<Eigen::Isometry3d>& poses,
                                        const Intrinsics& intrinsics) {
  std::vector<CullView> views;
  views.reserve(poses.size());
  for (const Eigen::Isometry3d& pose : poses) views.push_back({pose, render_depth(occluder, intrinsics, pose)});
  return views;
}

std::vector<bool> visible_vertices(const Mesh& mesh, const std::vector<CullView>& views, const Intrinsics& intrinsics,
                                   const CullOptions& options) {
  const size_t pixels = static_cast<size_t>(intrinsics.width) * intrinsics.height;
  if (pixels == 0 || !(intrinsics.fx > 0) || !(intrinsics.fy > 0))
    throw std::invalid_argument("cull_mesh: intrinsics need a positive size and focal lengths");
  for (size_t i = 0; i < views.size(); ++i)
    if (!views[i].depth.empty() && views[i].depth.size() != pixels)
      throw std::invalid_argument("cull_mesh: depth map of view " + std::to_string(i) + " has " +
                                  std::to_string(views[i].depth.size()) + " pixels, expected " + std::to_string(pixels));
  std::vector<bool> visible(mesh.vertices.size(), false);
  for (const CullView& view : views) {
    const Eigen::Isometry3d world_to_camera = view.camera_to_world.inverse();
    const bool test_occlusion = options.occlusion && !view.depth.empty();
    for (size_t v = 0; v < mesh.vertices.size(); ++v) {
      if (visible[v]) continue;
      const Eigen::Vector3d p = world_to_camera * mesh.vertices[v].cast<double>();
      if (!(p.z() > options.near)) continue;
      const double u = intrinsics.fx * p.x() / p.z() + intrinsics.cx, w = intrinsics.fy * p.y() / p.z() + intrinsics.cy;
      const double width = intrinsics.width, height = intrinsics.height;
      if (!(u >= -0.5 && u < width - 0.5 && w >= -0.5 && w < height - 0.5)) continue;
      if (test_occlusion) {
        // Any of the (up to) four pixel centres around the projection may confirm the vertex:
        // a vertex on the silhouette of the surface that recorded the depth would otherwise
        // fall on an empty pixel about half the time.
        const long x0 = static_cast<long>(std::floor(u)), y0 = static_cast<long>(std::floor(w));
        bool confirmed = false;
        for (long y = std::max(0L, y0); y <= std::min(y0 + 1, static_cast<long>(height) - 1) && !confirmed; ++y)
          for (long x = std::max(0L, x0); x <= std::min(x0 + 1, static_cast<long>(width) - 1) && !confirmed; ++x) {
            const float recorded = view.depth[static_cast<size_t>(y) * intrinsics.width + static_cast<size_t>(x)];
            // Where the depth map saw nothing there is nothing to confirm the vertex against.
            confirmed = recorded > 0.0f && p.z() <= recorded + options.occlusion_tolerance;
          }
        if (!confirmed) continue;
      }
      visible[v] = true;
    }
  }
  return visible;
}

Mesh cull_mesh(const Mesh& mesh, const std::vector<CullView>& views, const Intrinsics& intrinsics,
               const CullOptions& options) {
  validate_mesh(mesh);
  const std::vector<bool> visible = visible_vertices(mesh, views, intrinsics, options);
  Mesh kept;
  kept.vertices = mesh.vertices;
  kept.colours = mesh.colours;
  for (const Eigen::Vector3i& f : mesh.faces)
    if (visible[f[0]] && visible[f[1]] && visible[f[2]]) kept.faces.push_back(f);
  return remove_unreferenced_vertices(kept);
}

}  // namespace slaim::eval
