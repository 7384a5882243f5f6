#include "slaim/eval/mesh.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

namespace slaim::eval {

void validate_mesh(const Mesh& mesh) {
  if (!mesh.colors.empty() && mesh.colors.size() != mesh.vertices.size())
    throw std::invalid_argument("mesh has " + std::to_string(mesh.colors.size()) + " colours for " +
                                std::to_string(mesh.vertices.size()) + " vertices");
  const int n = static_cast<int>(mesh.vertices.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.faces[f][k] < 0 || mesh.faces[f][k] >= n)
        throw std::invalid_argument("mesh face " + std::to_string(f) + " refers to vertex " +
                                    std::to_string(mesh.faces[f][k]) + " of " + std::to_string(n));
}

double surface_area(const Mesh& mesh) {
  double area = 0.0;
  for (const Eigen::Vector3i& f : mesh.faces) {
    Eigen::Vector3d a = mesh.vertices[f[0]].cast<double>(), b = mesh.vertices[f[1]].cast<double>(),
                    c = mesh.vertices[f[2]].cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

double enclosed_volume(const Mesh& mesh) {
  double six_volume = 0.0;
  for (const Eigen::Vector3i& f : mesh.faces) {
    Eigen::Vector3d a = mesh.vertices[f[0]].cast<double>(), b = mesh.vertices[f[1]].cast<double>(),
                    c = mesh.vertices[f[2]].cast<double>();
    six_volume += a.dot(b.cross(c));
  }
  return six_volume / 6.0;
}

void append_mesh(Mesh& mesh, const Mesh& part) {
  const bool keep_colors = (mesh.vertices.empty() || mesh.has_colors()) && part.has_colors();
  if (!keep_colors) mesh.colors.clear();
  const int offset = static_cast<int>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), part.vertices.begin(), part.vertices.end());
  if (keep_colors) mesh.colors.insert(mesh.colors.end(), part.colors.begin(), part.colors.end());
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
        if (mesh.has_colors()) out.colors.push_back(mesh.colors[f[k]]);
      }
      g[k] = index;
    }
    out.faces.push_back(g);
  }
  return out;
}

std::vector<Eigen::Vector3f> sample_surface(const Mesh& mesh, size_t count, uint64_t seed) {
  std::vector<double> cumulative_area(mesh.faces.size());
  double total = 0.0;
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    Eigen::Vector3d a = mesh.vertices[face[0]].cast<double>(), b = mesh.vertices[face[1]].cast<double>(),
                    c = mesh.vertices[face[2]].cast<double>();
    total += 0.5 * (b - a).cross(c - a).norm();
    cumulative_area[f] = total;
  }
  if (count > 0 && !(total > 0.0)) throw std::invalid_argument("cannot sample a mesh with no surface area");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<Eigen::Vector3f> points;
  points.reserve(count);
  for (size_t i = 0; i < count; ++i) {
    const double target = uniform(rng) * total;
    size_t f = static_cast<size_t>(std::upper_bound(cumulative_area.begin(), cumulative_area.end(), target) -
                                   cumulative_area.begin());
    f = std::min(f, mesh.faces.size() - 1);
    // Square root of the first variate makes the barycentric sample uniform over the triangle.
    const double r1 = std::sqrt(uniform(rng)), r2 = uniform(rng);
    const Eigen::Vector3i& face = mesh.faces[f];
    Eigen::Vector3d a = mesh.vertices[face[0]].cast<double>(), b = mesh.vertices[face[1]].cast<double>(),
                    c = mesh.vertices[face[2]].cast<double>();
    points.push_back(((1.0 - r1) * a + r1 * (1.0 - r2) * b + r1 * r2 * c).cast<float>());
  }
  return points;
}

}  // namespace slaim::eval
