#pragma once
// Triangle meshes as plain containers with the edits every user needs, shared by the mesh
// files (io) and the metrics (eval).
#include <Eigen/Geometry>
#include <vector>

namespace slaim {

struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3f> colours;  // one per vertex in 0..1, or empty
  std::vector<Eigen::Vector3i> faces;   // counter-clockwise seen from outside (normal = (b-a) x (c-a))

  bool has_colours() const { return !colours.empty(); }
  bool empty() const { return faces.empty(); }
};

// Throws std::invalid_argument when a face index is out of range or colours do not match vertices.
void validate_mesh(const Mesh& mesh);
// Appends `part` to `mesh` (colours kept only if both have them or `mesh` is empty).
void append_mesh(Mesh& mesh, const Mesh& part);
Mesh transformed(const Mesh& mesh, const Eigen::Isometry3f& transform);
// Drops vertices that no face references, renumbering the faces.
Mesh remove_unreferenced_vertices(const Mesh& mesh);

}  // namespace slaim
