#pragma once
// Plain C++ (double) reference of compositing, the pyramid reduce and the losses, with
// analytic gradients: the GPU kernels are tested against it, and it against finite differences.
#include <Eigen/Core>
#include <vector>

#include "slaim/loss/pyramid.hpp"
#include "slaim/render/renderer.hpp"

namespace slaim::render::reference {

struct Ray {
  std::vector<double> z;        // sample depths along the camera axis (metres)
  std::vector<double> density;  // sigma per unit-cube length
  std::vector<Eigen::Vector3d> rgb;
  double measured_depth = 0;    // 0 invalid
};

struct Result {
  LossValues loss;
  std::vector<std::vector<double>> grad_density;
  std::vector<std::vector<Eigen::Vector3d>> grad_rgb;
  std::vector<Eigen::Vector3d> ray_colour;
  std::vector<double> ray_depth;
};

Result evaluate(const std::vector<Ray>& rays, const loss::PatchBatch& batch, const RenderOptions& render,
                const LossOptions& loss);

}  // namespace slaim::render::reference
