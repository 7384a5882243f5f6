#pragma once
// Culling a mesh to what the cameras saw (the Co-SLAM evaluation protocol): a face stays when
// each of its vertices lies inside the frustum of at least one camera and, seen from that
// camera, is not behind the surface recorded in its depth map (within a tolerance, at any of
// the four pixel centres around its projection).
#include <Eigen/Geometry>
#include <vector>

#include "slaim/eval/mesh.hpp"
#include "slaim/frame.hpp"

namespace slaim::eval {

struct CullView {
  Eigen::Isometry3d camera_to_world = Eigen::Isometry3d::Identity();
  // width * height metres, 0 = nothing seen; empty = frustum test only for this view.
  std::vector<float> depth;
};

struct CullOptions {
  bool occlusion = true;               // compare with the views' depth maps
  double occlusion_tolerance = 0.03;   // metres a vertex may lie behind the recorded surface
  double near = 0.01;                  // metres; vertices nearer the camera are outside its frustum
};

// Views at `poses` with depth maps rendered from `occluder` (usually the ground-truth mesh).
std::vector<CullView> render_cull_views(const Mesh& occluder, const std::vector<Eigen::Isometry3d>& poses,
                                        const Intrinsics& intrinsics);

// visible[v]: vertex v passes the frustum (and occlusion) test in at least one view.
std::vector<bool> visible_vertices(const Mesh& mesh, const std::vector<CullView>& views, const Intrinsics& intrinsics,
                                   const CullOptions& options = {});

// The faces whose three vertices are visible, without the vertices no face keeps.
Mesh cull_mesh(const Mesh& mesh, const std::vector<CullView>& views, const Intrinsics& intrinsics,
               const CullOptions& options = {});

}  // namespace slaim::eval
