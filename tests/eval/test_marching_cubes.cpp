#include <gtest/gtest.h>

#include <map>
#include <numbers>
#include <random>
#include <set>

#include "slaim/eval/marching_cubes.hpp"

namespace slaim::eval {
namespace {

DensityFunction sphere_density(const Eigen::Vector3f& center, float radius) {
  return [=](const std::vector<Eigen::Vector3f>& points, std::vector<float>& values) {
    for (size_t i = 0; i < points.size(); ++i) values[i] = radius - (points[i] - center).norm();
  };
}

// Every directed edge appears once and its reverse once: closed, manifold along edges, and
// consistently oriented.
void expect_closed_and_oriented(const Mesh& mesh) {
  std::map<std::pair<int, int>, int> directed;
  for (const Eigen::Vector3i& f : mesh.faces)
    for (int k = 0; k < 3; ++k) ++directed[{f[k], f[(k + 1) % 3]}];
  size_t problems = 0;
  for (const auto& [edge, count] : directed) {
    auto reverse = directed.find({edge.second, edge.first});
    if (count != 1 || reverse == directed.end() || reverse->second != 1) ++problems;
  }
  EXPECT_EQ(problems, 0u) << "of " << directed.size() << " directed edges";
}

TEST(MarchingCubes, SphereAreaAndVolumeWithinOnePercent) {
  const float radius = 0.7f;
  Eigen::AlignedBox3f box(Eigen::Vector3f::Constant(-1.0f), Eigen::Vector3f::Constant(1.0f));
  DensityGrid grid = sample_density_grid(box, Eigen::Vector3i(64, 64, 64), sphere_density({0.013f, -0.021f, 0.007f}, radius));
  Mesh mesh = marching_cubes(grid, 0.0f);
  const double area = surface_area(mesh), volume = enclosed_volume(mesh);
  const double true_area = 4.0 * std::numbers::pi * radius * radius;
  const double true_volume = 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
  EXPECT_NEAR(area / true_area, 1.0, 0.01) << area << " vs " << true_area;
  EXPECT_NEAR(volume / true_volume, 1.0, 0.01) << volume << " vs " << true_volume;
  expect_closed_and_oriented(mesh);
  for (const Eigen::Vector3f& v : mesh.vertices)
    EXPECT_NEAR((v - Eigen::Vector3f(0.013f, -0.021f, 0.007f)).norm(), radius, 0.002f);
}

TEST(MarchingCubes, OpposesDensityGradientWhateverTheIsoLevel) {
  // Density falling outwards with iso 0.5: the surface is the sphere of radius 0.5.
  Eigen::AlignedBox3f box(Eigen::Vector3f::Constant(-1.0f), Eigen::Vector3f::Constant(1.0f));
  DensityGrid grid = sample_density_grid(box, 0.05f, sphere_density(Eigen::Vector3f::Zero(), 1.0f));
  EXPECT_EQ(grid.resolution, Eigen::Vector3i(41, 41, 41));
  Mesh mesh = marching_cubes(grid, 0.5f);
  EXPECT_NEAR(enclosed_volume(mesh), 4.0 / 3.0 * std::numbers::pi * 0.125, 0.01);
}

TEST(MarchingCubes, RandomFieldsGiveClosedOrientedSurfacesInEveryConfiguration) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  std::set<int> seen;
  for (int trial = 0; trial < 4; ++trial) {
    const int n = 14;
    Eigen::AlignedBox3f box(Eigen::Vector3f::Zero(), Eigen::Vector3f::Ones());
    DensityGrid grid;
    grid.bounds = box;
    grid.resolution = Eigen::Vector3i(n, n, n);
    grid.values.resize(n * n * n);
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          const bool border = i == 0 || j == 0 || k == 0 || i == n - 1 || j == n - 1 || k == n - 1;
          grid.values[grid.index(i, j, k)] = border ? -1.0f : uniform(rng);
        }
    for (int k = 0; k + 1 < n; ++k)
      for (int j = 0; j + 1 < n; ++j)
        for (int i = 0; i + 1 < n; ++i) {
          int c = 0;
          for (int b = 0; b < 8; ++b)
            if (grid.values[grid.index(i + (b & 1), j + ((b >> 1) & 1), k + ((b >> 2) & 1))] > 0) c |= 1 << b;
          seen.insert(c);
        }
    Mesh mesh = marching_cubes(grid, 0.0f);
    ASSERT_FALSE(mesh.empty());
    expect_closed_and_oriented(mesh);
    EXPECT_GT(enclosed_volume(mesh), 0.0);
  }
  EXPECT_GT(seen.size(), 200u);
}

TEST(MarchingCubes, EveryConfigurationAloneIsClosedAndHasPositiveVolume) {
  // One cube surrounded by outside corners: each configuration's patch, closed off by the
  // neighbouring cubes, must enclose the inside corners.
  for (int configuration = 1; configuration < 256; ++configuration) {
    DensityGrid grid;
    grid.bounds = Eigen::AlignedBox3f(Eigen::Vector3f::Zero(), Eigen::Vector3f::Constant(3.0f));
    grid.resolution = Eigen::Vector3i(4, 4, 4);
    grid.values.assign(64, -1.0f);
    for (int c = 0; c < 8; ++c)
      if (configuration & (1 << c)) grid.values[grid.index(1 + (c & 1), 1 + ((c >> 1) & 1), 1 + ((c >> 2) & 1))] = 1.0f;
    Mesh mesh = marching_cubes(grid, 0.0f);
    SCOPED_TRACE("configuration " + std::to_string(configuration));
    expect_closed_and_oriented(mesh);
    EXPECT_GT(enclosed_volume(mesh), 0.0);
  }
  EXPECT_TRUE(marching_cubes_triangles(0).empty());
  EXPECT_TRUE(marching_cubes_triangles(255).empty());
  EXPECT_EQ(marching_cubes_triangles(1).size(), 1u);
  EXPECT_THROW(marching_cubes_triangles(256), std::invalid_argument);
}

TEST(MarchingCubes, CallbacksSeeBatchesNoLargerThanAsked) {
  size_t calls = 0, largest = 0, total = 0;
  DensityFunction density = [&](const std::vector<Eigen::Vector3f>& points, std::vector<float>& values) {
    ++calls;
    largest = std::max(largest, points.size());
    total += points.size();
    ASSERT_EQ(values.size(), points.size());
    for (size_t i = 0; i < points.size(); ++i) values[i] = 0.3f - points[i].norm();
  };
  Eigen::AlignedBox3f box(Eigen::Vector3f::Constant(-0.5f), Eigen::Vector3f::Constant(0.5f));
  DensityGrid grid = sample_density_grid(box, Eigen::Vector3i(11, 12, 13), density, 100);
  EXPECT_EQ(total, 11u * 12u * 13u);
  EXPECT_EQ(largest, 100u);
  EXPECT_EQ(calls, (total + 99) / 100);
  EXPECT_FLOAT_EQ(grid.values[grid.index(10, 11, 12)], 0.3f - std::sqrt(0.75f));

  Mesh mesh = marching_cubes(grid, 0.0f);
  size_t colour_calls = 0;
  colour_vertices(
      mesh,
      [&](const std::vector<Eigen::Vector3f>& points, std::vector<Eigen::Vector3f>& colours) {
        ++colour_calls;
        ASSERT_LE(points.size(), 50u);
        for (size_t i = 0; i < points.size(); ++i) colours[i] = (points[i] + Eigen::Vector3f::Constant(0.5f));
      },
      50);
  ASSERT_EQ(mesh.colours.size(), mesh.vertices.size());
  EXPECT_EQ(colour_calls, (mesh.vertices.size() + 49) / 50);
  for (size_t v = 0; v < mesh.vertices.size(); ++v)
    EXPECT_TRUE(mesh.colours[v].isApprox(mesh.vertices[v] + Eigen::Vector3f::Constant(0.5f)));
}

TEST(MarchingCubes, RejectsBadGrids) {
  auto zero = [](const std::vector<Eigen::Vector3f>&, std::vector<float>&) {};
  Eigen::AlignedBox3f box(Eigen::Vector3f::Zero(), Eigen::Vector3f::Ones());
  EXPECT_THROW(sample_density_grid(box, Eigen::Vector3i(1, 4, 4), zero), std::invalid_argument);
  EXPECT_THROW(sample_density_grid(Eigen::AlignedBox3f(), Eigen::Vector3i(4, 4, 4), zero), std::invalid_argument);
  auto shrink = [](const std::vector<Eigen::Vector3f>&, std::vector<float>& values) { values.pop_back(); };
  EXPECT_THROW(sample_density_grid(box, Eigen::Vector3i(4, 4, 4), shrink), std::runtime_error);
  DensityGrid bad;
  bad.resolution = Eigen::Vector3i(3, 3, 3);
  bad.values.resize(5);
  EXPECT_THROW(marching_cubes(bad, 0.0f), std::invalid_argument);
}

}  // namespace
}  // namespace slaim::eval

#include "mesh_shapes.hpp"
#include "slaim/eval/mesh_metrics.hpp"
#include "slaim/io/ply.hpp"

namespace slaim::eval {
namespace {

TEST(MarchingCubes, ExtractedSphereScoresLikeTheTrueOneThroughPly) {
  Eigen::AlignedBox3f box(Eigen::Vector3f::Constant(-0.6f), Eigen::Vector3f::Constant(0.6f));
  Mesh extracted = marching_cubes(sample_density_grid(box, 0.02f, sphere_density(Eigen::Vector3f::Zero(), 0.5f)), 0.0f);
  const auto path = std::filesystem::temp_directory_path() / "slaim_test_marching_sphere.ply";
  io::write_ply(path, extracted);
  const Mesh loaded = io::read_ply(path);
  ASSERT_EQ(loaded.faces.size(), extracted.faces.size());
  MeshMetricsOptions options;
  options.samples = 50000;
  const Mesh truth = test::uv_sphere(0.5f, 96, 192);
  const MeshMetrics m = reconstruction_metrics(loaded, truth, options);
  // Point-to-sample distances have a floor set by the sample spacing (about 4 mm here): the
  // same sphere tessellated differently shows it. The extracted surface must add little to it.
  const MeshMetrics floor = reconstruction_metrics(test::uv_sphere(0.5f, 64, 128), truth, options);
  EXPECT_GT(floor.accuracy, 0.003);
  EXPECT_LT(m.accuracy, floor.accuracy + 0.0003);
  EXPECT_LT(m.completion, floor.completion + 0.0003);
  EXPECT_EQ(m.completion_ratio, 1.0);
}

}  // namespace
}  // namespace slaim::eval
