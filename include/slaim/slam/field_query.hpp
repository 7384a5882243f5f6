#pragma once
// Evaluating the mapped field at world points in batches (meshing, colouring vertices).
#include <Eigen/Geometry>
#include <vector>

#include "slaim/slam/map.hpp"

namespace slaim::slam {

class FieldQuery {
 public:
  FieldQuery(Map& map, uint32_t batch_size = 1 << 16);
  // Density sigma (per unit-cube length) at every point; points outside the box get 0.
  void density(const std::vector<Eigen::Vector3f>& world_points, std::vector<float>& values);
  // Colour (0..1) at every point.
  void colour(const std::vector<Eigen::Vector3f>& world_points, std::vector<Eigen::Vector3f>& colours);
  // The density whose per-step opacity is one half: the surface level for marching cubes.
  float surface_density() const;

 private:
  void upload_positions(const std::vector<Eigen::Vector3f>& points, size_t first, size_t count);
  Map& map_;
  uint32_t batch_size_;
  field::NeuralField::Workspace workspace_;
  gpu::Buffer positions_, count_, density_, rgb_;
};

}  // namespace slaim::slam
