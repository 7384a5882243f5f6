#include <gtest/gtest.h>

#include "mesh_shapes.hpp"
#include "slaim/eval/cull.hpp"
#include "slaim/eval/mesh_render.hpp"

namespace slaim::eval {
namespace {

const Intrinsics kCamera{80, 60, 60, 60, 39.5, 29.5};

// Pixel (u, v) of a camera at the origin hits the plane n.x = d at this depth (0 if it misses).
double plane_depth(const Eigen::Vector3d& n, double d, int u, int v) {
  const Eigen::Vector3d ray((u - kCamera.cx) / kCamera.fx, (v - kCamera.cy) / kCamera.fy, 1.0);
  const double t = d / n.dot(ray);
  return t > 0 ? t : 0;
}

TEST(MeshRender, MatchesAnalyticDepthOfATiltedPlane) {
  // A large plane tilted about x, reaching behind the camera, so the near-plane clipping matters.
  Mesh plane = test::square(40.0f, 8, 0.0f);
  Eigen::Isometry3f pose = Eigen::Isometry3f::Identity();
  pose.linear() = Eigen::AngleAxisf(0.4f, Eigen::Vector3f::UnitX()).toRotationMatrix();
  pose.translation() = Eigen::Vector3f(0, 0, 3);
  plane = transformed(plane, pose);
  const Eigen::Vector3d normal = (pose.linear() * Eigen::Vector3f::UnitZ()).cast<double>();
  const double offset = normal.dot(Eigen::Vector3d(0, 0, 3));
  const std::vector<float> depth = render_depth(plane, kCamera, Eigen::Isometry3d::Identity());
  ASSERT_EQ(depth.size(), 80u * 60u);
  for (int v = 0; v < 60; ++v)
    for (int u = 0; u < 80; ++u) EXPECT_NEAR(depth[v * 80 + u], plane_depth(normal, offset, u, v), 2e-4) << u << "," << v;
}

TEST(MeshRender, NearerSurfaceWinsAndCameraPoseIsHonoured) {
  Mesh scene = test::square(10.0f, 2, 4.0f);
  append_mesh(scene, test::square(0.5f, 1, 2.0f));
  Eigen::Isometry3d pose(Eigen::Translation3d(0, 0, -1));  // one metre back: planes at 5 and 3
  const std::vector<float> depth = render_depth(scene, kCamera, pose);
  EXPECT_NEAR(depth[29 * 80 + 39], 3.0, 1e-5);
  EXPECT_NEAR(depth[0], 5.0, 1e-5);
  // The small square spans 0.5 m at 3 m: 0.5 / 3 * 60 = 10 pixels.
  size_t near_pixels = 0;
  for (float d : depth) near_pixels += std::abs(d - 3.0f) < 1e-4f;
  EXPECT_NEAR(double(near_pixels), 100.0, 25.0);
  Eigen::Isometry3d turned = Eigen::Isometry3d::Identity();
  turned.linear() = Eigen::AngleAxisd(3.14159, Eigen::Vector3d::UnitY()).toRotationMatrix();
  for (float d : render_depth(scene, kCamera, turned)) EXPECT_EQ(d, 0.0f);
}

TEST(MeshCull, KeepsOnlyFacesInsideSomeFrustum) {
  // Far wider than the 2.7 m the camera sees at 2 m; vertices 1 cm off the 0.2 m lattice keep
  // them off the frustum's edges.
  const Mesh wall = test::square(20.0f, 100, 2.0f, 0.01f, 0.01f);
  std::vector<CullView> views = {{Eigen::Isometry3d::Identity(), {}}};
  const Mesh kept = cull_mesh(wall, views, kCamera);
  ASSERT_FALSE(kept.empty());
  for (const Eigen::Vector3f& p : kept.vertices) {
    EXPECT_LE(std::abs(60 * p.x() / 2), 40.0f);
    EXPECT_LE(std::abs(60 * p.y() / 2), 30.0f);
  }
  // At 2 m the frustum spans -1.333 <= x < 1.333 and -1 <= y < 1; whole cells inside it
  // cover x in [-1.19, 1.21] and y in [-0.99, 0.81].
  EXPECT_NEAR(surface_area(kept), 2.4 * 1.8, 1e-3);
  // A second camera moved sideways adds its own part.
  views.push_back({Eigen::Isometry3d(Eigen::Translation3d(3, 0, 0)), {}});
  EXPECT_NEAR(surface_area(cull_mesh(wall, views, kCamera)), 2 * surface_area(kept), 1e-3);
}

TEST(MeshCull, RemovesWhatTheGroundTruthHides) {
  // A wall at 4 m behind a 1 m square screen at 2 m: the screen hides a 2 m square of the wall.
  const Intrinsics camera{320, 240, 240, 240, 159.5, 119.5};
  const Mesh wall = test::square(2.4f, 120, 4.0f), screen = test::square(1.0f, 10, 2.0f);
  Mesh scene = wall;
  append_mesh(scene, screen);
  const std::vector<CullView> views = render_cull_views(scene, {Eigen::Isometry3d::Identity()}, camera);
  const Mesh culled = cull_mesh(wall, views, camera);
  for (const Eigen::Vector3f& p : culled.vertices) EXPECT_FALSE(std::abs(p.x()) < 0.95f && std::abs(p.y()) < 0.95f) << p.transpose();
  const double hidden = 2.0 * 2.0;
  // Cells straddling the hidden square's 8 m outline go too: at most a 2 cm ring.
  EXPECT_NEAR(surface_area(culled), surface_area(wall) - hidden, 8 * 0.02);
  EXPECT_LT(surface_area(culled), surface_area(wall) - hidden + 1e-3);
  // The screen itself survives, and without the occlusion test so does the whole wall.
  EXPECT_NEAR(surface_area(cull_mesh(screen, views, camera)), 1.0, 1e-3);
  CullOptions no_occlusion;
  no_occlusion.occlusion = false;
  EXPECT_NEAR(surface_area(cull_mesh(wall, views, camera, no_occlusion)), surface_area(wall), 1e-3);
  // Within the tolerance, a surface slightly behind the recorded one stays.
  const Mesh behind = transformed(screen, Eigen::Isometry3f(Eigen::Translation3f(0, 0, 0.02f)));
  EXPECT_NEAR(surface_area(cull_mesh(behind, views, camera)), 1.0, 1e-3);
}

TEST(MeshCull, RejectsDepthMapsOfTheWrongSize) {
  const Mesh screen = test::square(1.0f, 2, 2.0f);
  std::vector<CullView> views = {{Eigen::Isometry3d::Identity(), std::vector<float>(10, 1.0f)}};
  EXPECT_THROW(cull_mesh(screen, views, kCamera), std::invalid_argument);
}

}  // namespace
}  // namespace slaim::eval
