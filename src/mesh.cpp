#include "slaim/mesh.hpp"

#include <stdexcept>
#include <string>

namespace slaim {

void validate_mesh(const Mesh& mesh) {
  if (!mesh.colours.empty() && mesh.colours.size() != mesh.vertices.size())
    throw std::invalid_argument("mesh has " + std::to_string(mesh.colours.size()) + " colours for " +
                                std::to_string(mesh.vertices.size()) + " vertices");
  const int n = static_cast<int>(mesh.vertices.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.faces[f][k] < 0 || mesh.faces[f][k] >= n)
        throw std::invalid_argument("mesh face " + std::to_string(f) + " refers to vertex " +
                                    std::to_string(mesh.faces[f][k]) + " of " + std::to_string(n));
}

void append_mesh(Mesh& mesh, const Mesh& part) {
  const bool keep_colours = (mesh.vertices.empty() || mesh.has_colours()) && part.has_colours();
  if (!keep_colours) mesh.colours.clear();
  const int offset = static_cast<int>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), part.vertices.begin(), part.vertices.end());
  if (keep_colours) mesh.colours.insert(mesh.colours.end(), part.colours.begin(), part.colours.end());
  for (const Eigen::Vector3i& f : part.faces) mesh.faces.push_back(f + Eigen::Vector3i::Constant(offset));
}

Mesh transformed(const Mesh& mesh, const Eigen::Isometry3f& transform) {
  Mesh out = mesh;
  for (Eigen::Vector3f& v : out.vertices) v = transform * v;
  return out;
}

Mesh remove_unreferenced_vertices(const Mesh& mesh) {
  std::vector<int> new_index(mesh.vertices.size(), -1);
  Mesh out;
  out.faces.reserve(mesh.faces.size());
  for (const Eigen::Vector3i& f : mesh.faces) {
    Eigen::Vector3i g;
    for (int k = 0; k < 3; ++k) {
      int& index = new_index[f[k]];
      if (index < 0) {
        index = static_cast<int>(out.vertices.size());
        out.vertices.push_back(mesh.vertices[f[k]]);
        if (mesh.has_colours()) out.colours.push_back(mesh.colours[f[k]]);
      }
      g[k] = index;
    }
    out.faces.push_back(g);
  }
  return out;
}

}  // namespace slaim
