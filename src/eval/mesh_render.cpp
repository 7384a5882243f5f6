#include "slaim/eval/mesh_render.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace slaim::eval {
namespace {

struct ScreenVertex {
  double u, v, inverse_depth;
};

void rasterise(const ScreenVertex& a, const ScreenVertex& b, const ScreenVertex& c, int width, int height,
               std::vector<float>& depth) {
  const double area = (b.u - a.u) * (c.v - a.v) - (b.v - a.v) * (c.u - a.u);
  if (area == 0.0 || !std::isfinite(area)) return;
  const double min_u = std::min({a.u, b.u, c.u}), max_u = std::max({a.u, b.u, c.u});
  const double min_v = std::min({a.v, b.v, c.v}), max_v = std::max({a.v, b.v, c.v});
  const int u0 = std::max(0, static_cast<int>(std::ceil(min_u))), u1 = std::min(width - 1, static_cast<int>(std::floor(max_u)));
  const int v0 = std::max(0, static_cast<int>(std::ceil(min_v))), v1 = std::min(height - 1, static_cast<int>(std::floor(max_v)));
  if (u0 > u1 || v0 > v1) return;
  const double inverse_area = 1.0 / area;
  for (int y = v0; y <= v1; ++y) {
    for (int x = u0; x <= u1; ++x) {
      // Barycentric weights from edge functions; the inclusive test leaves no gap between
      // neighbouring faces, and the depth test settles pixels both claim.
      const double w0 = ((b.u - x) * (c.v - y) - (b.v - y) * (c.u - x)) * inverse_area;
      const double w1 = ((c.u - x) * (a.v - y) - (c.v - y) * (a.u - x)) * inverse_area;
      const double w2 = 1.0 - w0 - w1;
      if (w0 < 0 || w1 < 0 || w2 < 0) continue;
      // 1/z is affine in screen space.
      const double inverse_depth = w0 * a.inverse_depth + w1 * b.inverse_depth + w2 * c.inverse_depth;
      if (!(inverse_depth > 0)) continue;
      const float z = static_cast<float>(1.0 / inverse_depth);
      float& stored = depth[static_cast<size_t>(y) * width + x];
      if (stored == 0.0f || z < stored) stored = z;
    }
  }
}

}  // namespace

std::vector<float> render_depth(const Mesh& mesh, const Intrinsics& intrinsics, const Eigen::Isometry3d& camera_to_world,
                                double near) {
  if (intrinsics.width == 0 || intrinsics.height == 0 || !(intrinsics.fx > 0) || !(intrinsics.fy > 0))
    throw std::invalid_argument("render_depth: intrinsics need a positive size and focal lengths");
  if (!(near > 0)) throw std::invalid_argument("render_depth: near plane must be positive");
  const int width = static_cast<int>(intrinsics.width), height = static_cast<int>(intrinsics.height);
  std::vector<float> depth(static_cast<size_t>(width) * height, 0.0f);
  const Eigen::Isometry3d world_to_camera = camera_to_world.inverse();
  std::vector<Eigen::Vector3d> camera(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) camera[i] = world_to_camera * mesh.vertices[i].cast<double>();

  auto project = [&](const Eigen::Vector3d& p) {
    return ScreenVertex{intrinsics.fx * p.x() / p.z() + intrinsics.cx, intrinsics.fy * p.y() / p.z() + intrinsics.cy,
                        1.0 / p.z()};
  };
  Eigen::Vector3d clipped[4];
  for (const Eigen::Vector3i& f : mesh.faces) {
    const Eigen::Vector3d* corners[3] = {&camera[f[0]], &camera[f[1]], &camera[f[2]]};
    int in_front = 0;
    for (const Eigen::Vector3d* p : corners) in_front += p->z() >= near;
    if (in_front == 0) continue;
    int count = 0;
    if (in_front == 3) {
      for (int k = 0; k < 3; ++k) clipped[count++] = *corners[k];
    } else {
      // Sutherland-Hodgman against the near plane: a triangle becomes a triangle or a quad.
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d& p = *corners[k];
        const Eigen::Vector3d& q = *corners[(k + 1) % 3];
        const bool p_in = p.z() >= near, q_in = q.z() >= near;
        if (p_in) clipped[count++] = p;
        if (p_in != q_in) clipped[count++] = p + (q - p) * ((near - p.z()) / (q.z() - p.z()));
      }
    }
    const ScreenVertex first = project(clipped[0]);
    for (int k = 1; k + 1 < count; ++k) rasterise(first, project(clipped[k]), project(clipped[k + 1]), width, height, depth);
  }
  return depth;
}

}  // namespace slaim::eval
