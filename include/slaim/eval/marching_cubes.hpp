#pragma once
// Marching cubes over a regular grid of densities that a callback fills in batches (the neural
// field evaluates points on the GPU, a batch at a time).
#include <Eigen/Geometry>
#include <array>
#include <functional>
#include <vector>

#include "slaim/eval/mesh.hpp"

namespace slaim::eval {

// Fills values[i] for every points[i]; `values` arrives sized to match.
using DensityFunction = std::function<void(const std::vector<Eigen::Vector3f>& points, std::vector<float>& values)>;
// Fills colours[i] (0..1) for every points[i]; `colours` arrives sized to match.
using ColourFunction =
    std::function<void(const std::vector<Eigen::Vector3f>& points, std::vector<Eigen::Vector3f>& colours)>;

// Samples on the corners of a regular lattice: resolution[a] samples along axis a from
// bounds.min() to bounds.max() inclusive, x fastest.
struct DensityGrid {
  Eigen::AlignedBox3f bounds;
  Eigen::Vector3i resolution = Eigen::Vector3i::Zero();
  std::vector<float> values;

  size_t index(int i, int j, int k) const {
    return static_cast<size_t>(i) + static_cast<size_t>(resolution.x()) *
                                        (static_cast<size_t>(j) + static_cast<size_t>(resolution.y()) * k);
  }
  Eigen::Vector3f spacing() const {
    return (bounds.max() - bounds.min()).cwiseQuotient((resolution - Eigen::Vector3i::Ones()).cast<float>());
  }
  Eigen::Vector3f point(int i, int j, int k) const {
    return bounds.min() + spacing().cwiseProduct(Eigen::Vector3f(float(i), float(j), float(k)));
  }
};

// Calls `density` with at most `batch_size` points at a time, in lattice order. Throws
// std::invalid_argument for an empty box or fewer than 2 samples along an axis.
DensityGrid sample_density_grid(const Eigen::AlignedBox3f& bounds, const Eigen::Vector3i& resolution,
                                const DensityFunction& density, size_t batch_size = 1 << 16);
// The largest lattice sample_density_grid builds from a voxel size: 2^30 samples, 4 GiB of
// values.
inline constexpr double kMaxDensityGridSamples = 1073741824.0;
// The samples per axis of a lattice whose spacing is at most `voxel_size` along every axis;
// throws std::invalid_argument naming the voxel size when the lattice would exceed
// kMaxDensityGridSamples.
Eigen::Vector3i density_grid_resolution(const Eigen::AlignedBox3f& bounds, float voxel_size);
// The lattice of density_grid_resolution(bounds, voxel_size).
DensityGrid sample_density_grid(const Eigen::AlignedBox3f& bounds, float voxel_size, const DensityFunction& density,
                                size_t batch_size = 1 << 16);

// The surface where the density crosses `iso`; corners with value > iso are inside (NaN counts
// as outside). Faces are oriented with normals pointing out, towards lower density; vertices
// on shared lattice edges are shared, so a surface that does not reach the grid's border is
// closed. Ambiguous cube faces separate the inside corners, the same way in both cubes that
// share the face, so the surface has no cracks.
Mesh marching_cubes(const DensityGrid& grid, float iso);

// Sets mesh.colours from `colour`, evaluated at most `batch_size` vertices at a time.
void colour_vertices(Mesh& mesh, const ColourFunction& colour, size_t batch_size = 1 << 16);

// The triangulation of each of the 256 corner configurations (bit c of the index: corner c,
// at offset (c & 1, c >> 1 & 1, c >> 2 & 1), is inside): triples of cube edge numbers, edge e
// joining the corners in marching_cubes_edge_corners()[e].
const std::vector<std::array<int, 3>>& marching_cubes_triangles(int configuration);
const std::array<std::array<int, 2>, 12>& marching_cubes_edge_corners();

}  // namespace slaim::eval
