#include <gtest/gtest.h>

#include "field_test_support.hpp"
#include "support/gpu_test.hpp"

namespace slaim::field {
namespace {

using namespace field::test;
using slaim::test::GpuTest;

// A field whose table is far from its tiny initial values, so every layer carries signal.
struct TestField {
  FieldConfig config;
  ParameterStore store;
  NeuralField field;
  explicit TestField(gpu::Context& context, FieldConfig c = small_config())
      : config(c), store(context), field(context, config, store) {
    std::mt19937 rng(21);
    std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
    auto table = store.download(kHashGrid);
    for (float& v : table) v = uniform(rng);
    store.upload(kHashGrid, table);
  }
  FieldReference reference() const {
    return FieldReference(config, store.download(kHashGrid), store.download(kGeometryMlp), store.download(kColourMlp));
  }
};

struct Upstream {
  std::vector<float> grad_density, grad_rgb;
};
Upstream random_upstream(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal;
  Upstream u;
  for (size_t i = 0; i < n; ++i) {
    u.grad_density.push_back(0.1f * normal(rng));
    u.grad_rgb.insert(u.grad_rgb.end(), {normal(rng), normal(rng), normal(rng), 0.0f});
  }
  return u;
}

struct Outputs {
  std::vector<float> density, rgb, position_gradients;
};

Outputs run_field(gpu::Context& context, TestField& t, const std::vector<Point>& points, const Upstream* upstream,
                  bool position_gradients, ParameterGradients parameter_gradients = ParameterGradients::compute) {
  const uint32_t n = static_cast<uint32_t>(points.size());
  auto workspace = t.field.make_workspace(n + 5);
  gpu::Buffer positions = upload_floats(context, as_vec4(points), "positions");
  gpu::Buffer count = count_buffer(context, n);
  gpu::Buffer density(context, n * 4, "density"), rgb(context, n * 16, "rgb"), dx(context, n * 16, "dx");
  gpu::Buffer gd = upload_floats(context, upstream ? upstream->grad_density : std::vector<float>(n), "grad density");
  gpu::Buffer gc = upload_floats(context, upstream ? upstream->grad_rgb : std::vector<float>(n * 4), "grad rgb");
  gpu::Recorder recorder(context);
  recorder.begin();
  t.store.record_zero_gradients(recorder);
  t.field.record_forward(recorder, workspace, positions, count, density, rgb, parameter_gradients);
  if (upstream)
    t.field.record_backward(recorder, workspace, positions, count, gd, gc, parameter_gradients,
                            position_gradients ? std::optional<gpu::BufferRange>(dx) : std::nullopt);
  recorder.submit_and_wait();
  return {density.download<float>(), rgb.download<float>(), dx.download<float>()};
}

double objective(const FieldReference& ref, const std::vector<Point>& points, const Upstream& u) {
  double total = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    auto s = ref.forward(points[i]);
    total += u.grad_density[i] * s.density;
    for (int c = 0; c < 3; ++c) total += u.grad_rgb[i * 4 + c] * s.rgb[c];
  }
  return total;
}

void check_forward(gpu::Context& context, const FieldConfig& config) {
  TestField t(context, config);
  auto points = test_points(t.config.grid, 400, 31);
  Outputs out = run_field(context, t, points, nullptr, false);
  FieldReference ref = t.reference();
  std::vector<double> density, rgb;
  std::vector<float> device_rgb;
  for (size_t i = 0; i < points.size(); ++i) {
    auto s = ref.forward(points[i]);
    density.push_back(s.density);
    for (int c = 0; c < 3; ++c) rgb.push_back(s.rgb[c]), device_rgb.push_back(out.rgb[i * 4 + c]);
  }
  expect_close(out.density, density, 1e-5, "density");
  expect_close(device_rgb, rgb, 1e-5, "rgb");
}

TEST_F(GpuTest, FieldForwardMatchesReference) {
  for (const auto& [name, config] : encoding_configs()) {
    SCOPED_TRACE(name);
    check_forward(ctx(), config);
  }
}

// Renderings that no backward pass follows (meshing, views, colour queries) keep nothing: their
// outputs are the kept-activation passes' own, and a backward pass after them is refused
// rather than reading what an earlier pass left in the workspace.
TEST_F(GpuTest, ForwardPassesThatKeepNothingGiveTheSameOutputsAndRefuseABackwardPass) {
  for (const auto& [name, config] : encoding_configs()) {
    SCOPED_TRACE(name);
    TestField t(ctx(), config);
    auto points = test_points(t.config.grid, 300, 32);
    Outputs full = run_field(ctx(), t, points, nullptr, false);
    Outputs masks = run_field(ctx(), t, points, nullptr, false, ParameterGradients::skip);
    const uint32_t n = static_cast<uint32_t>(points.size());
    auto workspace = t.field.make_workspace(n);
    gpu::Buffer positions = upload_floats(ctx(), as_vec4(points), "positions");
    gpu::Buffer count = count_buffer(ctx(), n);
    gpu::Buffer density(ctx(), n * 4, "density"), colour_density(ctx(), n * 4, "colour pass density");
    gpu::Buffer rgb(ctx(), n * 16, "rgb"), gd(ctx(), n * 4, "grad density"), gc(ctx(), n * 16, "grad rgb");
    gpu::Buffer dx(ctx(), n * 16, "dx"), scratch_density(ctx(), n * 4, "scratch density"), scratch_rgb(ctx(), n * 16, "scratch rgb");
    gpu::Recorder recorder(ctx());
    recorder.begin();
    // Each pass that keeps nothing follows one that kept the masks, which it must not leave usable.
    t.field.record_forward(recorder, workspace, positions, count, scratch_density, scratch_rgb, ParameterGradients::skip);
    t.field.record_density(recorder, workspace, positions, count, density);
    EXPECT_THROW(t.field.record_backward(recorder, workspace, positions, count, gd, gc, ParameterGradients::skip, dx),
                 std::logic_error);
    t.field.record_forward(recorder, workspace, positions, count, scratch_density, scratch_rgb, ParameterGradients::skip);
    t.field.record_colour(recorder, workspace, positions, count, colour_density, rgb);
    EXPECT_THROW(t.field.record_backward(recorder, workspace, positions, count, gd, gc, ParameterGradients::hash_grid,
                                         std::nullopt),
                 std::logic_error);
    // A workspace made for rendering alone serves the same passes and refuses the others.
    auto rendering = t.field.make_workspace(n, NeuralField::WorkspaceUse::rendering);
    gpu::Buffer rendered_density(ctx(), n * 4, "rendering workspace density"), rendered_rgb(ctx(), n * 16, "rendering rgb");
    t.field.record_colour(recorder, rendering, positions, count, rendered_density, rendered_rgb);
    EXPECT_THROW(t.field.record_forward(recorder, rendering, positions, count, scratch_density, scratch_rgb,
                                        ParameterGradients::skip),
                 std::logic_error);
    EXPECT_THROW(t.field.record_backward(recorder, rendering, positions, count, gd, gc, ParameterGradients::skip, dx),
                 std::logic_error);
    recorder.submit_and_wait();
    EXPECT_EQ(rendered_density.download<float>(), masks.density) << "the rendering workspace's density";
    EXPECT_EQ(rendered_rgb.download<float>(), masks.rgb) << "the rendering workspace's rgb";
    expect_close(density.download<float>(), std::vector<double>(full.density.begin(), full.density.end()), 1e-6,
                 "density only");
    EXPECT_EQ(colour_density.download<float>(), masks.density) << "the colour pass's density";
    EXPECT_EQ(rgb.download<float>(), masks.rgb) << "the colour pass's rgb";
    expect_close(masks.rgb, std::vector<double>(full.rgb.begin(), full.rgb.end()), 1e-6, "rgb without activations");
  }
}

void check_backward(gpu::Context& context, const FieldConfig& config) {
  TestField t(context, config);
  // Enough points for several workgroups of every kernel (512 samples a decoder-backward
  // workgroup, SLAIM_FIELD_WEIGHT_GRAD_CHUNK a weight-gradient one) and a last invocation with
  // fewer samples than it walks; the finite differences use the first 120.
  auto points = test_points(t.config.grid, 1100, 33);
  const size_t finite_difference_points = 120;
  Upstream u = random_upstream(points.size(), 34);
  Outputs out = run_field(context, t, points, &u, true);
  FieldReference ref = t.reference();
  auto grads = ref.zero_gradients();
  std::vector<float> device_dx;
  std::vector<double> reference_dx;
  std::vector<size_t> smooth;  // points away from ReLU kinks and cell faces
  for (size_t i = 0; i < points.size(); ++i) {
    ref.backward(points[i], u.grad_density[i], {u.grad_rgb[i * 4], u.grad_rgb[i * 4 + 1], u.grad_rgb[i * 4 + 2]}, grads);
    for (int d = 0; d < 3; ++d) device_dx.push_back(out.position_gradients[i * 4 + d]), reference_dx.push_back(grads.position[d]);
    if (i < finite_difference_points && ref.forward(points[i]).min_preactivation > 1e-4 &&
        ref.min_face_distance(points[i]) > 1e-4)
      smooth.push_back(i);
  }
  expect_close(t.store.download_gradients(kHashGrid), grads.hash_grid, 1e-5, "hash grid gradients");
  expect_close(t.store.download_gradients(kGeometryMlp), grads.geometry_mlp, 1e-5, "geometry gradients");
  expect_close(t.store.download_gradients(kColourMlp), grads.colour_mlp, 1e-5, "color gradients");
  expect_close(device_dx, reference_dx, 1e-5, "position gradients");

  // The reference backward against central differences of the reference forward, restricted
  // to points where the field is smooth.
  ASSERT_GT(smooth.size(), 60u);
  std::vector<Point> sp;
  Upstream su;
  for (size_t i : smooth) {
    sp.push_back(points[i]);
    su.grad_density.push_back(u.grad_density[i]);
    su.grad_rgb.insert(su.grad_rgb.end(), u.grad_rgb.begin() + i * 4, u.grad_rgb.begin() + i * 4 + 4);
  }
  auto sg = ref.zero_gradients();
  for (size_t k = 0; k < sp.size(); ++k)
    ref.backward(sp[k], su.grad_density[k], {su.grad_rgb[k * 4], su.grad_rgb[k * 4 + 1], su.grad_rgb[k * 4 + 2]}, sg);
  std::mt19937 rng(35);
  auto check_group = [&](std::vector<double> FieldReference::*member, const std::vector<double>& analytic, const char* what) {
    std::uniform_int_distribution<size_t> pick(0, analytic.size() - 1);
    for (int trial = 0; trial < 25; ++trial) {
      size_t e = pick(rng);
      const double h = 1e-6;
      FieldReference up = ref, down = ref;
      (up.*member)[e] += h;
      (down.*member)[e] -= h;
      double fd = (objective(up, sp, su) - objective(down, sp, su)) / (2 * h);
      EXPECT_NEAR(analytic[e], fd, 1e-6 * std::max(1.0, std::abs(fd))) << what << " entry " << e;
    }
  };
  check_group(&FieldReference::hash_grid, sg.hash_grid, "hash grid");
  check_group(&FieldReference::geometry_mlp, sg.geometry_mlp, "geometry mlp");
  check_group(&FieldReference::colour_mlp, sg.colour_mlp, "color mlp");
  for (size_t k = 0; k < sp.size(); ++k) {
    auto one = ref.zero_gradients();
    ref.backward(sp[k], su.grad_density[k], {su.grad_rgb[k * 4], su.grad_rgb[k * 4 + 1], su.grad_rgb[k * 4 + 2]}, one);
    for (int d = 0; d < 3; ++d) {
      const double h = 1e-7;
      std::vector<Point> a{sp[k]}, b{sp[k]};
      a[0][d] += h;
      b[0][d] -= h;
      Upstream single{{su.grad_density[k]}, {su.grad_rgb.begin() + k * 4, su.grad_rgb.begin() + k * 4 + 4}};
      double fd = (objective(ref, a, single) - objective(ref, b, single)) / (2 * h);
      EXPECT_NEAR(one.position[d], fd, 1e-5 * std::max(1.0, std::abs(fd))) << "point " << k << " dim " << d;
    }
  }
}

TEST_F(GpuTest, FieldBackwardMatchesReferenceAndFiniteDifferences) {
  for (const auto& [name, config] : encoding_configs()) {
    SCOPED_TRACE(name);
    check_backward(ctx(), config);
  }
}

TEST_F(GpuTest, BackwardWithoutParameterGradientsLeavesThemAndStillGivesPositionGradients) {
  for (const auto& [name, config] : encoding_configs()) {
    SCOPED_TRACE(name);
    TestField t(ctx(), config);
    auto points = test_points(t.config.grid, 100, 36);
    Upstream u = random_upstream(points.size(), 37);
    Outputs trained = run_field(ctx(), t, points, &u, true);
    Outputs frozen = run_field(ctx(), t, points, &u, true, ParameterGradients::skip);
    for (ParameterGroup g : kFieldGroups)
      for (float v : t.store.download_gradients(g)) ASSERT_EQ(v, 0.0f) << g.name();
    // The frozen pair keeps only the ReLU masks, the colour and o0 (field_mlp_forward_masks),
    // and its backward reads only those and goes on through the encoding in the same kernel:
    // the same outputs and position gradients, bit for bit.
    EXPECT_EQ(trained.density, frozen.density);
    EXPECT_EQ(trained.rgb, frozen.rgb);
    EXPECT_EQ(trained.position_gradients, frozen.position_gradients);
  }
}

// Decoders held fixed under a trained hash grid (local BA's local_freeze_decoders): the forward
// pass keeps only the masks, the decoders' backward writes the feature gradients, and the
// hash grid gets what the full pass gives it; the decoders get nothing.
TEST_F(GpuTest, AHashGridOnlyBackwardGivesTheFullPassGridAndPositionGradientsAndLeavesTheDecoders) {
  for (const auto& [name, config] : encoding_configs()) {
    SCOPED_TRACE(name);
    TestField t(ctx(), config);
    auto points = test_points(t.config.grid, 700, 40);
    Upstream u = random_upstream(points.size(), 41);
    Outputs trained = run_field(ctx(), t, points, &u, true);
    const std::vector<float> trained_grid = t.store.download_gradients(kHashGrid);
    Outputs grid_only = run_field(ctx(), t, points, &u, true, ParameterGradients::hash_grid);
    EXPECT_EQ(trained.density, grid_only.density);
    EXPECT_EQ(trained.rgb, grid_only.rgb);
    EXPECT_EQ(trained.position_gradients, grid_only.position_gradients);
    // The table's sums are float atomics, whose order is not fixed.
    expect_close(t.store.download_gradients(kHashGrid), std::vector<double>(trained_grid.begin(), trained_grid.end()),
                 1e-5, "hash grid gradients");
    double largest = 0.0;
    for (float v : trained_grid) largest = std::max(largest, double(std::abs(v)));
    EXPECT_GT(largest, 1e-3) << "the comparison needs gradients";
    for (ParameterGroup g : {kGeometryMlp, kColourMlp})
      for (float v : t.store.download_gradients(g)) ASSERT_EQ(v, 0.0f) << g.name();
  }
}

// The renderer's compacted backward pass: listing only the samples with a gradient (as the
// live samples before each ray's early stop are) changes no gradient, and writes no position
// gradient for the samples left out.
TEST_F(GpuTest, ABackwardPassOverListedSamplesEqualsTheFullPassWhereTheOthersHaveNone) {
  for (ParameterGradients mode : {ParameterGradients::compute, ParameterGradients::hash_grid, ParameterGradients::skip}) {
    SCOPED_TRACE(mode == ParameterGradients::compute     ? "parameter gradients"
                 : mode == ParameterGradients::hash_grid ? "hash grid only"
                                                         : "network fixed");
    TestField t(ctx());
    auto points = test_points(t.config.grid, 300, 38);
    const uint32_t n = static_cast<uint32_t>(points.size());
    Upstream u = random_upstream(n, 39);
    // Runs of four listed samples and three left out, like rays that stop early.
    std::vector<uint32_t> listed;
    for (uint32_t i = 0; i < n; ++i) {
      if (i % 7 < 4) {
        listed.push_back(i);
      } else {
        u.grad_density[i] = 0.0f;
        for (int c = 0; c < 4; ++c) u.grad_rgb[4 * i + c] = 0.0f;
      }
    }
    Outputs full = run_field(ctx(), t, points, &u, true, mode);
    const std::vector<float> full_grid = t.store.download_gradients(kHashGrid);
    const std::vector<float> full_geometry = t.store.download_gradients(kGeometryMlp);
    const std::vector<float> full_colour = t.store.download_gradients(kColourMlp);

    auto workspace = t.field.make_workspace(n);
    gpu::Buffer positions = upload_floats(ctx(), as_vec4(points), "positions");
    gpu::Buffer count = count_buffer(ctx(), n), listed_count = count_buffer(ctx(), static_cast<uint32_t>(listed.size()));
    gpu::Buffer index(ctx(), (listed.size() + 3) / 4 * 16, "sample index");  // whole texels
    index.upload(listed);
    gpu::Buffer density(ctx(), n * 4, "density"), rgb(ctx(), n * 16, "rgb");
    gpu::Buffer dx = upload_floats(ctx(), std::vector<float>(n * 4, 7.0f), "dx");
    gpu::Buffer gd = upload_floats(ctx(), u.grad_density, "grad density"), gc = upload_floats(ctx(), u.grad_rgb, "grad rgb");
    gpu::Recorder recorder(ctx());
    recorder.begin();
    t.store.record_zero_gradients(recorder);
    t.field.record_forward(recorder, workspace, positions, count, density, rgb, mode);
    t.field.record_backward(recorder, workspace, positions, listed_count, gd, gc, mode, dx, index.range());
    recorder.submit_and_wait();
    const std::vector<float> got_dx = dx.download<float>();
    for (uint32_t i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c) {
        if (i % 7 < 4)
          EXPECT_EQ(got_dx[4 * i + c], full.position_gradients[4 * i + c]) << "sample " << i;
        else
          EXPECT_EQ(got_dx[4 * i + c], 7.0f) << "sample " << i << " was left out";
      }
    if (mode != ParameterGradients::skip)
      // The sums run in another order (the weight gradients' chunks hold other samples).
      expect_close(t.store.download_gradients(kHashGrid), std::vector<double>(full_grid.begin(), full_grid.end()), 1e-5,
                   "hash grid gradients");
    if (mode == ParameterGradients::compute) {
      expect_close(t.store.download_gradients(kGeometryMlp),
                   std::vector<double>(full_geometry.begin(), full_geometry.end()), 1e-5, "geometry gradients");
      expect_close(t.store.download_gradients(kColourMlp), std::vector<double>(full_colour.begin(), full_colour.end()),
                   1e-5, "color gradients");
      double largest = 0.0;
      for (float v : full_geometry) largest = std::max(largest, double(std::abs(v)));
      EXPECT_GT(largest, 1e-3) << "the comparison needs gradients";
    } else {
      for (ParameterGroup g : kFieldGroups)
        if (mode == ParameterGradients::skip || g.name() != kHashGrid.name())
          for (float v : t.store.download_gradients(g)) ASSERT_EQ(v, 0.0f) << g.name();
    }
  }
}

TEST_F(GpuTest, ParameterGradientsNeedAForwardPassThatKeptEveryActivation) {
  TestField t(ctx());
  auto workspace = t.field.make_workspace(8);
  gpu::Buffer positions = upload_floats(ctx(), std::vector<float>(32, 0.5f), "positions");
  gpu::Buffer count = count_buffer(ctx(), 8);
  gpu::Buffer density(ctx(), 32, "density"), rgb(ctx(), 128, "rgb"), gd(ctx(), 32, "grad density"), gc(ctx(), 128, "grad rgb");
  gpu::Recorder recorder(ctx());
  recorder.begin();
  t.field.record_forward(recorder, workspace, positions, count, density, rgb, ParameterGradients::skip);
  EXPECT_THROW(t.field.record_backward(recorder, workspace, positions, count, gd, gc, ParameterGradients::compute, std::nullopt),
               std::logic_error);
  recorder.submit_and_wait();
}

TEST(FieldConfigTest, BadSettingsNameTheKey) {
  FieldConfig c;
  c.grid.finest_resolution = 4;
  try {
    validate(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("finest_resolution"), std::string::npos);
  }
}

}  // namespace
}  // namespace slaim::field
