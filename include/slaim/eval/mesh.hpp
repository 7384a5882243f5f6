#pragma once
// The geometry of triangle meshes that the reconstruction metrics need.
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "slaim/mesh.hpp"

namespace slaim::eval {

double surface_area(const Mesh& mesh);
// Signed volume enclosed by a closed, outward-oriented mesh (divergence theorem).
double enclosed_volume(const Mesh& mesh);

// `count` points uniformly distributed by area over the surface; the same mesh and seed give
// the same points.
std::vector<Eigen::Vector3f> sample_surface(const Mesh& mesh, size_t count, uint64_t seed);

}  // namespace slaim::eval
