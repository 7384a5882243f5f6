#include <gtest/gtest.h>

#include <random>

#include "field/field_test_support.hpp"
#include "support/field_reference.hpp"
#include "slaim/field/parameter_store.hpp"
#include "slaim/render/field_iteration.hpp"
#include "support/render_reference.hpp"
#include "slaim/slam/se3.hpp"
#include "support/gpu_test.hpp"

namespace slaim::render {
namespace {

using slam::exp_so3;

using test::GpuTest;

const field::ParameterGroup kPoses{"poses"};

// The whole chain on the host in double: pose offsets -> sample positions (the device's
// marching depths held fixed) -> FieldReference -> compositing, pyramid reduce and losses.
struct HostChain {
  const loss::PatchBatch& batch;
  Intrinsics intrinsics;
  SceneBox box;
  Eigen::Isometry3d base;
  RenderOptions render;
  loss::LossOptions loss;
  std::vector<std::vector<double>> depths;  // per ray, from the device's marching

  std::vector<std::array<double, 3>> positions(const std::array<double, 6>& offset, size_t ray) const {
    Eigen::Matrix3d rotation = exp_so3({offset[0], offset[1], offset[2]}) * base.linear();
    Eigen::Vector3d origin = base.translation() + Eigen::Vector3d(offset[3], offset[4], offset[5]);
    const Intrinsics& k = intrinsics;
    Eigen::Vector3d d = rotation * Eigen::Vector3d((batch.requests[4 * ray] - k.cx) / k.fx,
                                                   (batch.requests[4 * ray + 1] - k.cy) / k.fy, 1.0);
    std::vector<std::array<double, 3>> out;
    for (double z : depths[ray]) {
      Eigen::Vector3d x = box.to_unit(origin + z * d);
      out.push_back({x.x(), x.y(), x.z()});
    }
    return out;
  }

  struct Evaluation {
    double loss;
    reference::Result result;
    std::vector<std::vector<std::array<double, 3>>> points;
  };
  Evaluation evaluate(const field::FieldReference& field, const std::array<double, 6>& offset) const {
    Evaluation e;
    std::vector<reference::Ray> rays(depths.size());
    for (size_t r = 0; r < depths.size(); ++r) {
      rays[r].measured_depth = batch.requests[4 * r + 3];
      rays[r].z = depths[r];
      e.points.push_back(positions(offset, r));
      for (const auto& x : e.points.back()) {
        auto s = field.forward(x);
        rays[r].density.push_back(s.density);
        rays[r].rgb.emplace_back(s.rgb[0], s.rgb[1], s.rgb[2]);
      }
    }
    e.result = reference::evaluate(rays, batch, render, loss);
    e.loss = e.result.loss.total();
    return e;
  }
};

// transmittance_floor: the default, which no ray of this field reaches, or one that stops
// every ray about halfway (their opacities are about 0.03), so that the compacted backward
// pass over the live samples is what the double chain checks.
void check_whole_chain(gpu::Context& context, float transmittance_floor) {
  field::FieldConfig config = field::test::small_config();
  field::ParameterStore store(context);
  field::NeuralField field(context, config, store);
  std::mt19937 rng(5);
  {
    std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
    auto table = store.download(field::kHashGrid);
    for (float& v : table) v = uniform(rng);
    store.upload(field::kHashGrid, table);
  }
  std::array<double, 6> offset{0.01, -0.02, 0.015, 0.03, -0.01, 0.02};
  std::vector<float> offsets(12, 0.0f);
  for (int i = 0; i < 6; ++i) offsets[i] = float(offset[i]);
  store.add_group(kPoses, offsets);

  Intrinsics intrinsics{48, 40, 40.0, 40.0, 23.5, 19.5};
  Frame frame;
  frame.intrinsics = intrinsics;
  frame.rgb.resize(48 * 40 * 3);
  for (auto& c : frame.rgb) c = rng() % 256;
  frame.depth.resize(48 * 40);
  for (auto& d : frame.depth) d = rng() % 9 == 0 ? 0.0f : 0.12f + (rng() % 1000) * 1e-4f;
  auto pyramid = loss::build_pyramid(frame, 1);
  loss::PatchBatch batch = loss::sample_patches({&pyramid}, 1, {6}, rng);

  RenderOptions render;
  render.max_samples_per_ray = 40;
  render.grid_resolution = 32;
  render.transmittance_floor = transmittance_floor;
  loss::LossOptions loss;
  loss.sharpness = 2000;  // a wider target, so FD steps resolve it
  SceneBox box;
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.linear() = exp_so3({0.1, -0.2, 0.05});
  base.translation() = Eigen::Vector3d(0.1, -0.05, -0.2);

  Renderer renderer(context, render, loss, box, 512, 2);
  renderer.set_base_pose(0, base);
  OccupancyGrid occupancy(context, render.grid_resolution);
  occupancy.fill();
  occupancy.upload();
  FieldIteration iteration(renderer, field);
  gpu::Recorder recorder(context);
  recorder.begin();
  renderer.set_batch(recorder, batch, intrinsics);
  store.record_zero_gradients(recorder);
  iteration.record(recorder, store.parameters(kPoses), occupancy, field::ParameterGradients::compute,
                   store.gradients(kPoses));
  recorder.submit_and_wait();

  uint32_t n = batch.ray_count();
  auto ray_offsets = renderer.offsets_buffer().download<uint32_t>(0, n + 1);
  auto samples = renderer.sample_positions().buffer->download<float>(0, size_t(ray_offsets[n]) * 4);
  HostChain chain{batch, intrinsics, box, base, render, loss, {}};
  for (uint32_t r = 0; r < n; ++r) {
    chain.depths.emplace_back();
    for (uint32_t k = ray_offsets[r]; k < ray_offsets[r + 1]; ++k) chain.depths.back().push_back(samples[4 * k + 3]);
  }
  // The backward pass ran over the live samples only: each ray's samples before the
  // compositing's early stop, in order.
  const auto cells = renderer.depth_cell_buffer().download<float>(0, size_t(n) * 4);
  const auto weights = renderer.weights_buffer().download<float>(0, ray_offsets[n]);
  const uint32_t live = renderer.live_sample_count().buffer->download<uint32_t>(0, 1)[0];
  const auto live_index = renderer.live_sample_index().buffer->download<uint32_t>(0, std::max(live, 1u));
  std::vector<uint32_t> expected_live;
  uint32_t stopped_rays = 0;
  for (uint32_t r = 0; r < n; ++r) {
    const uint32_t used = static_cast<uint32_t>(cells[4 * r + 3]);
    ASSERT_LE(ray_offsets[r] + used, ray_offsets[r + 1]) << "ray " << r;
    for (uint32_t k = ray_offsets[r]; k < ray_offsets[r + 1]; ++k) {
      if (k < ray_offsets[r] + used) expected_live.push_back(k);
      else EXPECT_EQ(weights[k], 0.0f) << "a sample past ray " << r << "'s stop has a weight";
    }
    if (ray_offsets[r] + used < ray_offsets[r + 1]) ++stopped_rays;
  }
  ASSERT_EQ(live, expected_live.size());
  EXPECT_EQ(std::vector<uint32_t>(live_index.begin(), live_index.begin() + live), expected_live);
  if (transmittance_floor > 0.5f)
    EXPECT_EQ(stopped_rays, n) << "every ray should stop early, so that the compacted pass is exercised";
  else
    EXPECT_EQ(stopped_rays, 0u);
  EXPECT_GT(live, 0u);

  field::FieldReference reference(config, store.download(field::kHashGrid), store.download(field::kGeometryMlp),
                                  store.download(field::kColourMlp));
  auto base_eval = chain.evaluate(reference, offset);
  EXPECT_NEAR(renderer.read_losses().total(), base_eval.loss, 1e-3 * std::abs(base_eval.loss));

  // Pose: device gradients against central differences of the double chain.
  auto pose_grad = store.download_gradients(kPoses);
  for (int c = 0; c < 6; ++c) {
    auto plus = offset, minus = offset;
    plus[c] += 1e-6;
    minus[c] -= 1e-6;
    double fd = (chain.evaluate(reference, plus).loss - chain.evaluate(reference, minus).loss) / 2e-6;
    EXPECT_NEAR(pose_grad[c], fd, 2e-2 * std::abs(fd) + 1e-3) << "pose component " << c;
  }

  // Field parameters: device gradients against the double chain's analytic gradients, and
  // those against central differences for a few parameters of each group.
  field::FieldReference::Gradients host = reference.zero_gradients();
  for (uint32_t r = 0; r < n; ++r)
    for (size_t k = 0; k < chain.depths[r].size(); ++k) {
      const auto& g = base_eval.result.grad_rgb[r][k];
      reference.backward(base_eval.points[r][k], base_eval.result.grad_density[r][k], {g.x(), g.y(), g.z()}, host);
    }
  struct Group {
    field::ParameterGroup group;
    std::vector<double>* host;
    std::vector<double> field::FieldReference::*values;
  };
  for (Group group : {Group{field::kGeometryMlp, &host.geometry_mlp, &field::FieldReference::geometry_mlp},
                      Group{field::kColourMlp, &host.colour_mlp, &field::FieldReference::colour_mlp},
                      Group{field::kHashGrid, &host.hash_grid, &field::FieldReference::hash_grid}}) {
    auto device = store.download_gradients(group.group);
    const std::string_view name = group.group.name();
    ASSERT_EQ(device.size(), group.host->size());
    double scale = 0;
    for (double g : *group.host) scale = std::max(scale, std::abs(g));
    ASSERT_GT(scale, 0) << name;
    for (size_t i = 0; i < device.size(); ++i)
      ASSERT_NEAR(device[i], (*group.host)[i], 2e-3 * scale) << name << " " << i;
    // The largest few gradients, by finite differences of the whole double chain.
    std::vector<size_t> order(device.size());
    std::iota(order.begin(), order.end(), 0);
    std::partial_sort(order.begin(), order.begin() + 3, order.end(),
                      [&](size_t a, size_t b) { return std::abs((*group.host)[a]) > std::abs((*group.host)[b]); });
    for (int j = 0; j < 3; ++j) {
      size_t i = order[j];
      field::FieldReference plus = reference, minus = reference;
      (plus.*group.values)[i] += 1e-6;
      (minus.*group.values)[i] -= 1e-6;
      double fd = (chain.evaluate(plus, offset).loss - chain.evaluate(minus, offset).loss) / 2e-6;
      EXPECT_NEAR((*group.host)[i], fd, 1e-3 * std::abs(fd) + 1e-6) << name << " " << i;
    }
  }
}

TEST_F(GpuTest, WholeChainGradientsMatchTheDoubleChainAndFiniteDifferences) { check_whole_chain(ctx(), 1e-4f); }

TEST_F(GpuTest, WholeChainGradientsOverRaysThatStopEarlyMatchTheDoubleChain) { check_whole_chain(ctx(), 0.97f); }

}  // namespace
}  // namespace slaim::render
