#pragma once
// A CPU z-buffer rasteriser for depth maps of meshes: the occlusion test of mesh culling and
// the depth L1 metric render through it.
#include <Eigen/Geometry>
#include <vector>

#include "slaim/eval/mesh.hpp"
#include "slaim/frame.hpp"

namespace slaim::eval {

// Depth along the optical axis (metres) of the nearest surface at every pixel centre
// (pixel (u, v) looks along ((u - cx) / fx, (v - cy) / fy, 1) in camera coordinates: x right,
// y down, z forward), 0 where no surface is hit. Row-major, width * height. Both sides of
// every face are seen; surfaces nearer than `near` are clipped away.
std::vector<float> render_depth(const Mesh& mesh, const Intrinsics& intrinsics, const Eigen::Isometry3d& camera_to_world,
                                double near = 0.01);

}  // namespace slaim::eval
