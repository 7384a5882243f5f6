#include "slaim/eval/marching_cubes.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace slaim::eval {
namespace {

Eigen::Vector3d corner_position(int corner) { return Eigen::Vector3d(corner & 1, (corner >> 1) & 1, (corner >> 2) & 1); }

// Edges 0-3 run along x, 4-7 along y, 8-11 along z; each starts at the corner with that bit clear.
struct EdgeTable {
  std::array<std::array<int, 2>, 12> corners{};
  std::array<int, 12> axis{};
  int between(int a, int b) const {
    for (int e = 0; e < 12; ++e)
      if ((corners[e][0] == a && corners[e][1] == b) || (corners[e][0] == b && corners[e][1] == a)) return e;
    return -1;
  }
};

EdgeTable build_edges() {
  EdgeTable table;
  int e = 0;
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 8; ++c)
      if (!(c & (1 << a))) {
        table.corners[e] = {c, c | (1 << a)};
        table.axis[e] = a;
        ++e;
      }
  return table;
}

const EdgeTable& edges() {
  static const EdgeTable table = build_edges();
  return table;
}

// The triangulation is derived from the cube's topology rather than typed in: on each cube
// face the crossed edges pair up into segments of the surface's boundary with the face; the
// segments, oriented so that the inside corners lie on their right when the face is seen
// from outside the cube, chain into closed loops, and each loop becomes a triangle fan.
// A face with four crossed edges (inside corners diagonal) is resolved by cutting each inside
// corner off on its own; both cubes sharing the face decide the same, so no crack opens.
std::vector<std::array<int, 3>> triangulate(int configuration) {
  const EdgeTable& table = edges();
  auto inside = [&](int corner) { return (configuration >> corner) & 1; };
  struct Segment {
    int from, to;
  };
  std::vector<Segment> segments;
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    for (int side = 0; side < 2; ++side) {
      Eigen::Vector3d normal = Eigen::Vector3d::Zero();
      normal[axis] = side ? 1.0 : -1.0;
      const int base = side << axis;
      const int cycle[4] = {base, base | (1 << u), base | (1 << u) | (1 << v), base | (1 << v)};
      auto add_segment = [&](int edge_a, int edge_b, const Eigen::Vector3d& inside_point) {
        const Eigen::Vector3d p = 0.5 * (corner_position(table.corners[edge_a][0]) + corner_position(table.corners[edge_a][1]));
        const Eigen::Vector3d q = 0.5 * (corner_position(table.corners[edge_b][0]) + corner_position(table.corners[edge_b][1]));
        if ((q - p).cross(inside_point - p).dot(normal) > 0) std::swap(edge_a, edge_b);
        segments.push_back({edge_a, edge_b});
      };
      std::vector<int> crossed;
      Eigen::Vector3d inside_sum = Eigen::Vector3d::Zero();
      int inside_count = 0;
      for (int k = 0; k < 4; ++k) {
        if (inside(cycle[k])) {
          inside_sum += corner_position(cycle[k]);
          ++inside_count;
        }
        if (inside(cycle[k]) != inside(cycle[(k + 1) % 4])) crossed.push_back(table.between(cycle[k], cycle[(k + 1) % 4]));
      }
      if (crossed.size() == 2) {
        add_segment(crossed[0], crossed[1], inside_sum / inside_count);
      } else if (crossed.size() == 4) {
        for (int k = 0; k < 4; ++k)
          if (inside(cycle[k]))
            add_segment(table.between(cycle[(k + 3) % 4], cycle[k]), table.between(cycle[k], cycle[(k + 1) % 4]),
                        corner_position(cycle[k]));
      }
    }
  }
  std::array<int, 12> next;
  next.fill(-1);
  for (const Segment& s : segments) next[s.from] = s.to;
  std::vector<std::array<int, 3>> triangles;
  std::array<bool, 12> used{};
  for (const Segment& s : segments) {
    if (used[s.from]) continue;
    std::vector<int> loop;
    for (int e = s.from; !used[e]; e = next[e]) {
      if (next[e] < 0) throw std::logic_error("marching cubes: open boundary loop in configuration " + std::to_string(configuration));
      used[e] = true;
      loop.push_back(e);
    }
    for (size_t k = 1; k + 1 < loop.size(); ++k) triangles.push_back({loop[0], loop[k], loop[k + 1]});
  }
  return triangles;
}

const std::array<std::vector<std::array<int, 3>>, 256>& triangle_table() {
  static const auto table = [] {
    std::array<std::vector<std::array<int, 3>>, 256> t;
    for (int c = 0; c < 256; ++c) t[c] = triangulate(c);
    return t;
  }();
  return table;
}

}  // namespace

const std::vector<std::array<int, 3>>& marching_cubes_triangles(int configuration) {
  if (configuration < 0 || configuration > 255)
    throw std::invalid_argument("marching cubes configuration " + std::to_string(configuration) + " is not in 0..255");
  return triangle_table()[configuration];
}

const std::array<std::array<int, 2>, 12>& marching_cubes_edge_corners() { return edges().corners; }

DensityGrid sample_density_grid(const Eigen::AlignedBox3f& bounds, const Eigen::Vector3i& resolution,
                                const DensityFunction& density, size_t batch_size) {
  if (bounds.isEmpty() || !(bounds.sizes().array() > 0).all())
    throw std::invalid_argument("density grid bounds are empty");
  if ((resolution.array() < 2).any())
    throw std::invalid_argument("density grid needs at least 2 samples per axis");
  if (batch_size == 0) throw std::invalid_argument("density grid batch size must be positive");
  DensityGrid grid;
  grid.bounds = bounds;
  grid.resolution = resolution;
  const size_t total = static_cast<size_t>(resolution.x()) * resolution.y() * resolution.z();
  grid.values.resize(total);
  std::vector<Eigen::Vector3f> points;
  std::vector<float> values;
  for (size_t first = 0; first < total; first += batch_size) {
    const size_t count = std::min(batch_size, total - first);
    points.resize(count);
    for (size_t n = 0; n < count; ++n) {
      const size_t index = first + n;
      const int i = static_cast<int>(index % resolution.x());
      const int j = static_cast<int>((index / resolution.x()) % resolution.y());
      const int k = static_cast<int>(index / (static_cast<size_t>(resolution.x()) * resolution.y()));
      points[n] = grid.point(i, j, k);
    }
    values.assign(count, 0.0f);
    density(points, values);
    if (values.size() != count)
      throw std::runtime_error("density callback returned " + std::to_string(values.size()) + " values for " +
                               std::to_string(count) + " points");
    std::copy(values.begin(), values.end(), grid.values.begin() + static_cast<std::ptrdiff_t>(first));
  }
  return grid;
}

Eigen::Vector3i density_grid_resolution(const Eigen::AlignedBox3f& bounds, float voxel_size) {
  if (!(voxel_size > 0)) throw std::invalid_argument("density grid voxel size must be positive");
  Eigen::Vector3i resolution;
  double total = 1;
  for (int a = 0; a < 3; ++a) {
    const double samples = std::max(2.0, double(std::ceil(bounds.sizes()[a] / voxel_size - 1e-4f)) + 1);
    total *= samples;
    resolution[a] = samples < 2e9 ? static_cast<int>(samples) : 0;
  }
  // The grid holds a float per sample, and marching cubes about as much again.
  if (total > kMaxDensityGridSamples) {
    char message[256];
    std::snprintf(message, sizeof(message),
                  "a voxel size of %g m gives a grid of %.3g samples over %.3g x %.3g x %.3g m, more than the %.3g "
                  "allowed (4 GiB of values); choose a larger voxel size",
                  voxel_size, total, bounds.sizes().x(), bounds.sizes().y(), bounds.sizes().z(),
                  double(kMaxDensityGridSamples));
    throw std::invalid_argument(message);
  }
  return resolution;
}

DensityGrid sample_density_grid(const Eigen::AlignedBox3f& bounds, float voxel_size, const DensityFunction& density,
                                size_t batch_size) {
  return sample_density_grid(bounds, density_grid_resolution(bounds, voxel_size), density, batch_size);
}

Mesh marching_cubes(const DensityGrid& grid, float iso) {
  const Eigen::Vector3i& n = grid.resolution;
  if ((n.array() < 2).any() || grid.values.size() != static_cast<size_t>(n.x()) * n.y() * n.z())
    throw std::invalid_argument("density grid values do not match its resolution");
  const EdgeTable& table = edges();
  const auto& triangles = triangle_table();
  auto is_inside = [&](size_t index) { return grid.values[index] > iso; };

  Mesh mesh;
  // Keyed by lattice point * 3 + axis of the edge leaving it, so neighbouring cubes share vertices.
  std::unordered_map<uint64_t, int> vertex_of_edge;
  auto vertex = [&](int i, int j, int k, int edge) {
    const int a = table.corners[edge][0];
    const int i0 = i + (a & 1), j0 = j + ((a >> 1) & 1), k0 = k + ((a >> 2) & 1);
    const int axis = table.axis[edge];
    const size_t p0 = grid.index(i0, j0, k0);
    const uint64_t key = static_cast<uint64_t>(p0) * 3 + axis;
    auto [it, inserted] = vertex_of_edge.try_emplace(key, static_cast<int>(mesh.vertices.size()));
    if (inserted) {
      const int i1 = i0 + (axis == 0), j1 = j0 + (axis == 1), k1 = k0 + (axis == 2);
      const float v0 = grid.values[p0], v1 = grid.values[grid.index(i1, j1, k1)];
      // NaN on one end (outside by definition) puts the vertex at the midpoint.
      float t = 0.5f;
      if (std::isfinite(v0) && std::isfinite(v1) && v1 != v0) t = std::clamp((iso - v0) / (v1 - v0), 0.0f, 1.0f);
      mesh.vertices.push_back((1.0f - t) * grid.point(i0, j0, k0) + t * grid.point(i1, j1, k1));
    }
    return it->second;
  };

  for (int k = 0; k + 1 < n.z(); ++k)
    for (int j = 0; j + 1 < n.y(); ++j)
      for (int i = 0; i + 1 < n.x(); ++i) {
        int configuration = 0;
        for (int c = 0; c < 8; ++c)
          if (is_inside(grid.index(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)))) configuration |= 1 << c;
        for (const std::array<int, 3>& t : triangles[configuration])
          mesh.faces.emplace_back(vertex(i, j, k, t[0]), vertex(i, j, k, t[1]), vertex(i, j, k, t[2]));
      }
  return mesh;
}

void colour_vertices(Mesh& mesh, const ColourFunction& colour, size_t batch_size) {
  if (batch_size == 0) throw std::invalid_argument("colour batch size must be positive");
  mesh.colours.resize(mesh.vertices.size());
  std::vector<Eigen::Vector3f> points, colours;
  for (size_t first = 0; first < mesh.vertices.size(); first += batch_size) {
    const size_t count = std::min(batch_size, mesh.vertices.size() - first);
    points.assign(mesh.vertices.begin() + static_cast<std::ptrdiff_t>(first),
                  mesh.vertices.begin() + static_cast<std::ptrdiff_t>(first + count));
    colours.assign(count, Eigen::Vector3f::Zero());
    colour(points, colours);
    if (colours.size() != count)
      throw std::runtime_error("colour callback returned " + std::to_string(colours.size()) + " colours for " +
                               std::to_string(count) + " points");
    std::copy(colours.begin(), colours.end(), mesh.colours.begin() + static_cast<std::ptrdiff_t>(first));
  }
}

}  // namespace slaim::eval
