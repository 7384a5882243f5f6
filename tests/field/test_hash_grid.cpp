#include <gtest/gtest.h>

#include <algorithm>

#include "field_test_support.hpp"
#include "slaim/gpu/primitives.hpp"
#include "support/gpu_test.hpp"

namespace slaim::field {
namespace {

using namespace field::test;
using slaim::test::GpuTest;

std::vector<float> random_table(const HashGridConfig& grid, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  std::vector<float> table(hash_grid_parameter_count(grid));
  for (float& v : table) v = uniform(rng);
  return table;
}

struct GridRun {
  std::vector<float> features, table_gradients, position_gradients;
};

GridRun run_grid(gpu::Context& context, const HashGridConfig& grid_config, const std::vector<float>& table_values,
                 const std::vector<Point>& points, const std::vector<float>& feature_grads, bool table_grads,
                 bool position_grads, uint32_t backward_walk = 0) {
  HashGrid grid(context, grid_config);
  if (backward_walk != 0) grid.set_backward_walk(backward_walk);
  const uint32_t n = static_cast<uint32_t>(points.size());
  gpu::Buffer table = upload_floats(context, table_values, "table");
  gpu::Buffer gradients = upload_floats(context, std::vector<float>(table_values.size(), 0.0f), "table gradients");
  gpu::Buffer positions = upload_floats(context, as_vec4(points), "positions");
  gpu::Buffer count = count_buffer(context, n);
  gpu::Buffer features(context, size_t(n) * grid.output_width() * 4, "features");
  gpu::Buffer dfeatures = upload_floats(context, feature_grads, "feature gradients");
  // A stale value where the backward must write every sample's position gradient.
  gpu::Buffer dpositions = upload_floats(context, std::vector<float>(size_t(n) * 4, 7.0f), "position gradients");
  gpu::Buffer args(context, 2 * gpu::kBindingAlignment, "args");
  gpu::Primitives primitives(context);
  gpu::Recorder recorder(context);
  recorder.begin();
  primitives.dispatch_args(recorder, count, 0, HashGrid::kGroupSize, args.range(0, 12));
  primitives.dispatch_args(recorder, count, 0, grid.backward_group_size(), args.range(gpu::kBindingAlignment, 12));
  grid.record_forward(recorder, table, positions, count, args.range(0, 12), features);
  if (table_grads || position_grads)
    grid.record_backward(recorder, table, positions, count, args.range(gpu::kBindingAlignment, 12), dfeatures,
                         table_grads ? std::optional<gpu::BufferRange>(gradients) : std::nullopt,
                         position_grads ? std::optional<gpu::BufferRange>(dpositions) : std::nullopt);
  recorder.submit_and_wait();
  GridRun run;
  run.features = features.download<float>();
  run.table_gradients = gradients.download<float>();
  run.position_gradients = dpositions.download<float>();
  return run;
}

FieldReference reference_for(const FieldConfig& config, const std::vector<float>& table) {
  return FieldReference(config, table, initial_geometry_mlp(config), initial_colour_mlp(config));
}

std::vector<float> random_feature_grads(size_t count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal;
  std::vector<float> g(count);
  for (float& v : g) v = normal(rng);
  return g;
}

TEST(HashGridLevels, DenseWhereTheLevelFitsItsTableHashedElsewhere) {
  HashGridConfig c = small_config().grid;
  auto levels = grid_levels(c);
  ASSERT_EQ(levels.size(), 16u);
  EXPECT_FLOAT_EQ(levels[0].scale, 3.0f);
  EXPECT_EQ(levels[0].resolution, 4u);
  EXPECT_FALSE(levels[0].hashed);
  EXPECT_EQ(levels[0].size, 64u);
  EXPECT_NEAR(levels[15].scale, 95.0, 1e-4);
  EXPECT_TRUE(levels[15].hashed);
  EXPECT_EQ(levels[15].size, 4096u);
  uint32_t offset = 0;
  bool seen_dense = false, seen_hashed = false;
  for (const GridLevel& l : levels) {
    EXPECT_EQ(l.offset, offset);
    EXPECT_EQ(l.hashed, uint64_t(l.resolution) * l.resolution * l.resolution > 4096u);
    offset += l.size;
    (l.hashed ? seen_hashed : seen_dense) = true;
  }
  EXPECT_TRUE(seen_dense && seen_hashed);
  EXPECT_EQ(hash_grid_parameter_count(c), size_t(offset) * 2);
  HashGridConfig defaults;
  auto d = grid_levels(defaults);
  EXPECT_NEAR(d[15].scale, 511.0, 1e-3);
  EXPECT_THROW(grid_levels(HashGridConfig{.levels = 0}), std::invalid_argument);
  EXPECT_THROW(grid_levels(HashGridConfig{.features_per_level = 3}), std::invalid_argument);
}

TEST(HashGridInit, SeededUniformInTheBound) {
  HashGridConfig c = small_config().grid;
  auto a = initial_hash_grid(c), b = initial_hash_grid(c);
  EXPECT_EQ(a, b);
  c.seed = 4;
  EXPECT_NE(a, initial_hash_grid(c));
  float lo = 1, hi = -1;
  for (float v : a) lo = std::min(lo, v), hi = std::max(hi, v);
  EXPECT_GE(lo, -1e-4f);
  EXPECT_LE(hi, 1e-4f);
  EXPECT_LT(lo, -0.9e-4f);
  EXPECT_GT(hi, 0.9e-4f);
}

void expect_encoding_matches_reference(gpu::Context& context, const FieldConfig& config,
                                       const std::vector<float>& table, const std::vector<Point>& points) {
  FieldReference ref = reference_for(config, table);
  GridRun run = run_grid(context, config.grid, table, points, {}, false, false);
  std::vector<double> expected;
  for (const Point& p : points) {
    auto f = ref.encode(p);
    expected.insert(expected.end(), f.begin(), f.end());
  }
  expect_close(run.features, expected, 1e-5, "features");
}

TEST_F(GpuTest, EncodeMatchesReferenceOnRandomBoundaryFaceAndCornerPoints) {
  for (uint32_t features : {2u, 1u, 4u}) {
    FieldConfig config = small_config();
    config.grid.features_per_level = features;
    config.grid.levels = features == 4 ? 8 : 16;
    auto table = random_table(config.grid, 11);
    auto points = test_points(config.grid, 500, 5);
    expect_encoding_matches_reference(ctx(), config, table, points);
  }
}

TEST_F(GpuTest, EncodeAtDefaultResolutionMatchesReference) {
  FieldConfig config;  // 16 levels, 2^16 entries, resolution 16 .. 512
  auto table = random_table(config.grid, 12);
  auto points = test_points(config.grid, 300, 6);
  expect_encoding_matches_reference(ctx(), config, table, points);
}

TEST_F(GpuTest, MaxActiveLevelZeroesTheFinerLevels) {
  FieldConfig config = small_config();
  config.grid.max_active_level = 5;
  auto table = random_table(config.grid, 13);
  auto points = test_points(config.grid, 50, 7);
  GridRun run = run_grid(ctx(), config.grid, table, points, random_feature_grads(points.size() * 32, 1), true, false);
  FieldReference ref = reference_for(config, table);
  std::vector<double> expected;
  for (size_t i = 0; i < points.size(); ++i) {
    auto f = ref.encode(points[i]);
    for (uint32_t k = 10; k < 32; ++k) EXPECT_EQ(run.features[i * 32 + k], 0.0f);
    expected.insert(expected.end(), f.begin(), f.end());
  }
  expect_close(run.features, expected, 1e-5, "features");
  auto levels = grid_levels(config.grid);
  for (size_t e = size_t(levels[5].offset) * 2; e < run.table_gradients.size(); ++e)
    ASSERT_EQ(run.table_gradients[e], 0.0f) << "gradient reached an inactive level at " << e;
}

TEST_F(GpuTest, TableAndPositionGradientsMatchReferenceAndFiniteDifferences) {
  FieldConfig config = small_config();
  auto table = random_table(config.grid, 14);
  auto points = test_points(config.grid, 200, 8);
  auto dfeat = random_feature_grads(points.size() * 32, 2);
  FieldReference ref = reference_for(config, table);
  GridRun run = run_grid(ctx(), config.grid, table, points, dfeat, true, true);

  std::vector<double> table_grad(table.size(), 0.0), position_grad;
  for (size_t i = 0; i < points.size(); ++i) {
    std::vector<double> g(dfeat.begin() + i * 32, dfeat.begin() + (i + 1) * 32);
    auto dx = ref.encode_position_gradient(points[i], g, &table_grad);
    position_grad.insert(position_grad.end(), {dx[0], dx[1], dx[2], 0.0});
  }
  expect_close(run.table_gradients, table_grad, 1e-5, "table gradients");

  // Position gradients: only away from cell faces, where the encoding is differentiable.
  std::vector<float> device_dx;
  std::vector<double> reference_dx;
  size_t checked = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    if (ref.min_face_distance(points[i]) < 1e-4) continue;
    ++checked;
    for (int d = 0; d < 3; ++d) {
      device_dx.push_back(run.position_gradients[i * 4 + d]);
      reference_dx.push_back(position_grad[i * 4 + d]);
    }
    // Central differences of L = dfeat . features in double.
    for (int d = 0; d < 3; ++d) {
      const double h = 1e-7;
      Point a = points[i], b = points[i];
      a[d] += h;
      b[d] -= h;
      auto fa = ref.encode(a), fb = ref.encode(b);
      double fd = 0;
      for (int k = 0; k < 32; ++k) fd += dfeat[i * 32 + k] * (fa[k] - fb[k]) / (2 * h);
      EXPECT_NEAR(position_grad[i * 4 + d], fd, 1e-6 * std::max(1.0, std::abs(fd))) << "point " << i << " dim " << d;
    }
  }
  EXPECT_GT(checked, 150u);
  expect_close(device_dx, reference_dx, 1e-5, "position gradients");

  // Table entries: the encoding is linear in the table, so differences are exact up to rounding.
  std::mt19937 rng(3);
  std::uniform_int_distribution<size_t> pick(0, table.size() - 1);
  for (int t = 0; t < 40; ++t) {
    size_t e = pick(rng);
    FieldReference up = ref, down = ref;
    const double h = 1e-3;
    up.hash_grid[e] += h;
    down.hash_grid[e] -= h;
    double fd = 0;
    for (size_t i = 0; i < points.size(); ++i) {
      auto fa = up.encode(points[i]), fb = down.encode(points[i]);
      for (int k = 0; k < 32; ++k) fd += dfeat[i * 32 + k] * (fa[k] - fb[k]) / (2 * h);
    }
    EXPECT_NEAR(table_grad[e], fd, 1e-8 * std::max(1.0, std::abs(fd))) << "entry " << e;
  }
}

// Samples along rays share cells with their neighbours at most levels (the backward merges
// their table contributions before scattering): short and long steps, repeated points, rows of
// zero gradient and a count that is no multiple of the samples one invocation walks.
TEST_F(GpuTest, GradientsOfSamplesAlongRaysMatchReference) {
  FieldConfig config = small_config();
  auto table = random_table(config.grid, 17);
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> uniform(0.1, 0.9);
  std::normal_distribution<double> normal;
  std::vector<Point> points;
  const double steps[] = {0.0, 1e-3, 4e-3, 2e-2};
  for (int ray = 0; points.size() < 203; ++ray) {
    Point o{uniform(rng), uniform(rng), uniform(rng)}, d{normal(rng), normal(rng), normal(rng)};
    double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int k = 0; k < 13 && points.size() < 203; ++k) {
      Point p;
      for (int c = 0; c < 3; ++c) p[c] = to_float(std::clamp(o[c] + d[c] / len * steps[ray % 4] * k, 0.0, 1.0));  // the device's value
      points.push_back(p);
    }
  }
  auto dfeat = random_feature_grads(points.size() * 32, 4);
  for (size_t i = 0; i < points.size(); i += 5)
    for (int k = 0; k < 32; ++k) dfeat[i * 32 + k] = (k / 2) % 3 == 0 ? 0.0f : dfeat[i * 32 + k];
  FieldReference ref = reference_for(config, table);
  std::vector<double> table_grad(table.size(), 0.0), position_grad;
  for (size_t i = 0; i < points.size(); ++i) {
    std::vector<double> g(dfeat.begin() + i * 32, dfeat.begin() + (i + 1) * 32);
    auto dx = ref.encode_position_gradient(points[i], g, &table_grad);
    position_grad.insert(position_grad.end(), {dx[0], dx[1], dx[2], 0.0});
  }
  // The device's own walk, the other device kind's, one sample, and walks longer than the rays
  // and than the batch.
  for (uint32_t walk : {0u, 1u, 16u, 64u, 256u}) {
    SCOPED_TRACE("backward walk " + std::to_string(walk));
    GridRun run = run_grid(ctx(), config.grid, table, points, dfeat, true, true, walk);
    expect_close(run.table_gradients, table_grad, 1e-5, "table gradients");
    std::vector<float> device_dx;
    std::vector<double> reference_dx;
    for (size_t i = 0; i < points.size(); ++i) {
      if (ref.min_face_distance(points[i]) < 1e-4) continue;
      for (int d = 0; d < 3; ++d) {
        device_dx.push_back(run.position_gradients[i * 4 + d]);
        reference_dx.push_back(position_grad[i * 4 + d]);
      }
    }
    EXPECT_GT(device_dx.size(), 3u * 150u);
    expect_close(device_dx, reference_dx, 1e-5, "position gradients");
  }
}

TEST_F(GpuTest, CompareAndSwapGivesTheSameTableGradientsAsNativeAtomics) {
  FieldConfig config = small_config();
  auto table = random_table(config.grid, 15);
  auto points = test_points(config.grid, 2000, 9);
  auto dfeat = random_feature_grads(points.size() * 32, 3);
  GridRun native = run_grid(ctx(), config.grid, table, points, dfeat, true, false);
  GridRun cas = run_grid(slaim::test::cas_context(), config.grid, table, points, dfeat, true, false);
  // Atomics add in no fixed order, so the two sums may differ by rounding: the bound is
  // relative to the sum of the magnitudes of each entry's contributions.
  FieldReference ref = reference_for(config, table);
  std::vector<double> magnitude(table.size(), 0.0);
  for (size_t i = 0; i < points.size(); ++i) {
    std::vector<double> g(32);
    for (int k = 0; k < 32; ++k) g[k] = std::abs(dfeat[i * 32 + k]);
    ref.encode_position_gradient(points[i], g, &magnitude);
  }
  size_t touched = 0;
  for (size_t e = 0; e < table.size(); ++e) {
    if (magnitude[e] > 0) ++touched;
    ASSERT_LE(std::abs(double(cas.table_gradients[e]) - native.table_gradients[e]), 1e-6 * magnitude[e])
        << "entry " << e << ": CAS " << cas.table_gradients[e] << ", native " << native.table_gradients[e];
  }
  EXPECT_GT(touched, 10000u);
}

TEST_F(GpuTest, CountIsReadOnTheDevice) {
  FieldConfig config = small_config();
  auto table = random_table(config.grid, 16);
  auto points = test_points(config.grid, 100, 10);
  HashGrid grid(ctx(), config.grid);
  gpu::Buffer tableb = upload_floats(ctx(), table, "table");
  gpu::Buffer positions = upload_floats(ctx(), as_vec4(points), "positions");
  gpu::Buffer count = count_buffer(ctx(), 37);
  std::vector<float> sentinel(points.size() * 32, -7.0f);
  gpu::Buffer features = upload_floats(ctx(), sentinel, "features");
  gpu::Buffer args(ctx(), 256, "args");
  gpu::Primitives primitives(ctx());
  gpu::Recorder recorder(ctx());
  recorder.begin();
  primitives.dispatch_args(recorder, count, 0, HashGrid::kGroupSize, args.range(0, 12));
  grid.record_forward(recorder, tableb, positions, count, args.range(0, 12), features);
  recorder.submit_and_wait();
  auto out = features.download<float>();
  for (size_t i = 0; i < out.size(); ++i) {
    if (i < 37 * 32)
      ASSERT_NE(out[i], -7.0f) << i;
    else
      ASSERT_EQ(out[i], -7.0f) << i;
  }
}

}  // namespace
}  // namespace slaim::field
