#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "field_test_support.hpp"
#include "support/gpu_test.hpp"

namespace slaim::field {
namespace {

using namespace field::test;
using slaim::test::GpuTest;

// The field to learn: a red sphere of radius 0.25 at the cube's centre (density 8) in a
// faint blue box (density 0.5).
struct Target {
  double density;
  std::array<double, 3> rgb;
};
Target sphere_scene(const Point& x) {
  double r = std::sqrt((x[0] - 0.5) * (x[0] - 0.5) + (x[1] - 0.5) * (x[1] - 0.5) + (x[2] - 0.5) * (x[2] - 0.5));
  if (r < 0.25) return {8.0, {0.9, 0.1, 0.1}};
  return {0.5, {0.1, 0.2, 0.8}};
}

// L = mean over points of ((sigma - t)/8)^2 + |rgb - c|^2, with gradients formed on the host.
TEST_F(GpuTest, FitsAColouredSphereWithinAFixedNumberOfAdamSteps) {
  FieldConfig config = small_config();
  ParameterStore store(ctx());
  NeuralField field(ctx(), config, store);
  Adam adam(ctx(), store);
  add_field_groups(adam, AdamSettings{}.learning_rate);
  const uint32_t n = 4096, steps = 150;
  auto workspace = field.make_workspace(n);
  gpu::Buffer positions(ctx(), n * 16, "positions"), count = count_buffer(ctx(), n);
  gpu::Buffer density(ctx(), n * 4, "density"), rgb(ctx(), n * 16, "rgb");
  gpu::Buffer grad_density(ctx(), n * 4, "grad density"), grad_rgb(ctx(), n * 16, "grad rgb");
  gpu::Recorder recorder(ctx());
  std::mt19937 rng(41);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  std::vector<Point> points(n);
  double first_loss = 0, last_loss = 0;
  for (uint32_t step = 0; step < steps; ++step) {
    for (Point& p : points) p = {uniform(rng), uniform(rng), uniform(rng)};
    positions.upload(as_vec4(points));
    recorder.begin();
    field.record_forward(recorder, workspace, positions, count, density, rgb, ParameterGradients::compute);
    recorder.submit_and_wait();
    auto d = density.download<float>();
    auto c = rgb.download<float>();
    std::vector<float> gd(n), gc(n * 4, 0.0f);
    double loss = 0;
    for (uint32_t i = 0; i < n; ++i) {
      Target t = sphere_scene(points[i]);
      double e = (d[i] - t.density) / 8.0;
      loss += e * e;
      gd[i] = float(2 * e / 8.0 / n);
      for (int k = 0; k < 3; ++k) {
        double ec = c[i * 4 + k] - t.rgb[k];
        loss += ec * ec;
        gc[i * 4 + k] = float(2 * ec / n);
      }
    }
    loss /= n;
    if (step == 0) first_loss = loss;
    last_loss = loss;
    grad_density.upload(gd);
    grad_rgb.upload(gc);
    recorder.begin();
    store.record_zero_gradients(recorder);
    field.record_backward(recorder, workspace, positions, count, grad_density, grad_rgb, ParameterGradients::compute,
                          std::nullopt);
    adam.record_step(recorder);
    recorder.submit_and_wait();
  }
  std::printf("sphere fit: loss %.5f after 1 step, %.5f after %u steps\n", first_loss, last_loss, steps);
  EXPECT_GT(first_loss, 0.3);
  EXPECT_LT(last_loss, 0.02);
}

}  // namespace
}  // namespace slaim::field
