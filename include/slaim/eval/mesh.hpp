#pragma once
// Triangle meshes as plain containers, and the geometry the reconstruction metrics need.
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

namespace slaim {

struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3f> colors;  // one per vertex in 0..1, or empty
  std::vector<Eigen::Vector3i> faces;   // counter-clockwise seen from outside (normal = (b-a) x (c-a))

  bool has_colors() const { return !colors.empty(); }
  bool empty() const { return faces.empty(); }
};

}  // namespace slaim

namespace slaim::eval {

// Throws std::invalid_argument when a face index is out of range or colours do not match vertices.
void validate_mesh(const Mesh& mesh);

double surface_area(const Mesh& mesh);
// Signed volume enclosed by a closed, outward-oriented mesh (divergence theorem).
double enclosed_volume(const Mesh& mesh);

// Appends `part` to `mesh` (colours kept only if both have them or `mesh` is empty).
void append_mesh(Mesh& mesh, const Mesh& part);
Mesh transformed(const Mesh& mesh, const Eigen::Isometry3f& transform);
// Drops vertices that no face references, renumbering the faces.
Mesh remove_unreferenced_vertices(const Mesh& mesh);

// `count` points uniformly distributed by area over the surface; the same mesh and seed give
// the same points.
std::vector<Eigen::Vector3f> sample_surface(const Mesh& mesh, size_t count, uint64_t seed);

}  // namespace slaim::eval
