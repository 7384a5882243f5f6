#include "slaim/eval/mesh.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

namespace slaim::eval {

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
