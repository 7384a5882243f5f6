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
  std::vector<double> dt;       // unit-cube step length per sample; empty: render.step for all
  std::vector<double> density;  // sigma per unit-cube length
  std::vector<Eigen::Vector3d> rgb;
  double measured_depth = 0;    // 0 invalid
};

struct Result {
  loss::LossValues loss;
  std::vector<std::vector<double>> grad_density;
  std::vector<std::vector<Eigen::Vector3d>> grad_rgb;
  std::vector<Eigen::Vector3d> ray_colour;
  std::vector<double> ray_depth;
};

Result evaluate(const std::vector<Ray>& rays, const loss::PatchBatch& batch, const RenderOptions& render,
                const loss::LossOptions& loss);

// The marcher's walk along one unit-cube ray x = o + z d over [z0, z1): fixed or cone steps,
// guided samples within fine_band of a measured depth (reserved out of the budget), samples
// kept in occupied cells of `bits`, at most max_samples. Returns (x, z) and dt per sample.
struct MarchSample {
  Eigen::Vector3d x;
  double z = 0, dt = 0;
};
std::vector<MarchSample> march(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double z0, double z1,
                               double measured_depth, const std::vector<uint32_t>& bits, const RenderOptions& render);

// Occupancy kernels, in the order record_update runs them.
void occupancy_seed(std::vector<float>& thickness, const std::vector<uint32_t>& newly_seen, float value);
void occupancy_decay(std::vector<float>& thickness, float decay);
// samples: vec4 (unit xyz, z) per sample.
void occupancy_scatter(std::vector<float>& thickness, const std::vector<float>& samples,
                       const std::vector<float>& density, const std::vector<float>& sample_dt, uint32_t resolution);
double occupancy_mean(const std::vector<float>& thickness);
std::vector<uint32_t> occupancy_bits(const std::vector<float>& thickness, float threshold,
                                     const std::vector<uint32_t>& forced, const std::vector<uint32_t>& seen);

}  // namespace slaim::render::reference
