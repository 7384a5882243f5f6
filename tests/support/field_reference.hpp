#pragma once
#include <array>
#include <vector>

#include "slaim/field/neural_field.hpp"

namespace slaim::field {

// The field in plain C++ and double precision: the same math and parameter layout as the
// device kernels, for tests (this module's and others'). Level scales are the device's floats.
struct FieldReference {
  FieldConfig config;
  std::vector<double> hash_grid, geometry_mlp, colour_mlp;

  FieldReference(const FieldConfig& config, const std::vector<float>& hash_grid,
                 const std::vector<float>& geometry_mlp, const std::vector<float>& colour_mlp);

  struct Sample {
    std::vector<double> features;      // L*F
    std::vector<double> hidden1;       // after ReLU
    std::vector<double> geometry_out;  // o0 .. o15
    std::vector<double> hidden2;       // after ReLU
    double density = 0;
    std::array<double, 3> rgb{};
    double min_preactivation = 0;  // distance of the nearest hidden unit from its ReLU kink
  };
  static constexpr double kDensityMaxLog = 88.0;      // sigma = exp(min(o0, 88))
  static constexpr double kDensityGradMaxLog = 15.0;  // d sigma / d o0 = exp(min(o0, 15))
  std::vector<double> encode(const std::array<double, 3>& x) const;
  Sample forward(const std::array<double, 3>& x) const;

  struct Gradients {
    std::vector<double> hash_grid, geometry_mlp, colour_mlp;
    std::array<double, 3> position{};
  };
  // Adds the gradients of L = grad_density * density + grad_rgb . rgb at x into `out`
  // (sized by zero_gradients); the position gradient is overwritten.
  void backward(const std::array<double, 3>& x, double grad_density, const std::array<double, 3>& grad_rgb,
                Gradients& out) const;
  Gradients zero_gradients() const;

  // The hash grid alone: dL/d(position) for dL/d(features) at x, adding dL/d(table) into
  // table_grad when given.
  std::vector<double> encode_position_gradient(const std::array<double, 3>& x, const std::vector<double>& grad_features,
                                               std::vector<double>* table_grad) const;

  // Distance (in cell units) from x to the nearest cell face of any active level; finite
  // differences across a face are meaningless.
  double min_face_distance(const std::array<double, 3>& x) const;

 private:
  std::vector<GridLevel> levels_;
  void encode_backward(const std::array<double, 3>& x, const std::vector<double>& grad_features,
                       std::vector<double>* table_grad, std::array<double, 3>* position_grad) const;
};

}  // namespace slaim::field
