#include <gtest/gtest.h>

#include <random>

#include "mesh_shapes.hpp"
#include "slaim/eval/mesh_metrics.hpp"

namespace slaim::eval {
namespace {

TEST(MeshSampling, UniformByAreaAndSeeded) {
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {10, 0, 0}, {13, 0, 0}, {10, 2, 0}};
  mesh.faces = {{0, 1, 2}, {3, 4, 5}};  // areas 0.5 and 3
  const auto points = sample_surface(mesh, 70000, 3);
  size_t in_small = 0;
  for (const Eigen::Vector3f& p : points) {
    ASSERT_EQ(p.z(), 0.0f);
    if (p.x() < 5) {
      ++in_small;
      EXPECT_LE(p.x() + p.y(), 1.0f + 1e-5f);
      EXPECT_GE(std::min(p.x(), p.y()), -1e-6f);
    } else {
      EXPECT_LE((p.x() - 10) / 3 + p.y() / 2, 1.0f + 1e-5f);
    }
  }
  EXPECT_NEAR(double(in_small) / points.size(), 0.5 / 3.5, 0.005);
  // Uniform inside a triangle: the centroid of the samples is the triangle's centroid.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& p : points)
    if (p.x() < 5) centroid += p.cast<double>();
  centroid /= double(in_small);
  EXPECT_NEAR(centroid.x(), 1.0 / 3.0, 0.01);
  EXPECT_NEAR(centroid.y(), 1.0 / 3.0, 0.01);
  EXPECT_EQ(sample_surface(mesh, 10, 3), sample_surface(mesh, 10, 3));
  EXPECT_NE(sample_surface(mesh, 10, 3), sample_surface(mesh, 10, 4));
}

TEST(MeshMetrics, NearestDistancesMatchBruteForce) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> uniform(-1, 1);
  std::vector<Eigen::Vector3f> points(2000), queries(300);
  for (auto& p : points) p = {uniform(rng), uniform(rng), uniform(rng)};
  for (auto& q : queries) q = {uniform(rng), uniform(rng), 2 * uniform(rng)};
  const std::vector<float> fast = nearest_distances(queries, points);
  for (size_t i = 0; i < queries.size(); ++i) {
    float best = 1e9f;
    for (const auto& p : points) best = std::min(best, (p - queries[i]).norm());
    EXPECT_NEAR(fast[i], best, 1e-6f) << i;
  }
}

TEST(MeshMetrics, AMeshAgainstItselfScoresZero) {
  const Mesh mesh = test::uv_sphere(0.5f, 24, 48);
  const MeshMetrics m = reconstruction_metrics(mesh, mesh);
  EXPECT_EQ(m.samples, 200000u);
  EXPECT_EQ(m.accuracy, 0.0);
  EXPECT_EQ(m.completion, 0.0);
  EXPECT_EQ(m.completion_ratio, 1.0);
}

TEST(MeshMetrics, ACopyOffsetByOneCentimetreScoresAboutOneCentimetre) {
  const Mesh plane = test::square(1.0f, 20, 2.0f);
  Mesh offset = transformed(plane, Eigen::Isometry3f(Eigen::Translation3f(0, 0, 0.01f)));
  MeshMetrics m = reconstruction_metrics(offset, plane);
  // Nearest samples also differ in-plane by about half their 2 mm spacing.
  EXPECT_NEAR(m.accuracy, 0.01, 0.0005);
  EXPECT_NEAR(m.completion, 0.01, 0.0005);
  EXPECT_EQ(m.completion_ratio, 1.0);

  const Mesh sphere = test::uv_sphere(0.5f, 48, 96), larger = test::uv_sphere(0.51f, 48, 96);
  m = reconstruction_metrics(larger, sphere);
  EXPECT_NEAR(m.accuracy, 0.01, 0.0005);
  EXPECT_NEAR(m.completion, 0.01, 0.0005);

  const Mesh far = transformed(plane, Eigen::Isometry3f(Eigen::Translation3f(0, 0, 0.1f)));
  m = reconstruction_metrics(far, plane);
  EXPECT_NEAR(m.accuracy, 0.1, 0.002);
  EXPECT_EQ(m.completion_ratio, 0.0);
}

TEST(MeshMetrics, AHalfReconstructionIsAccurateButHalfComplete) {
  const Mesh plane = test::square(1.0f, 20, 0.0f);
  Mesh half = plane;
  half.faces.clear();
  for (const Eigen::Vector3i& f : plane.faces)
    if (plane.vertices[f[0]].x() <= 0 && plane.vertices[f[1]].x() <= 0 && plane.vertices[f[2]].x() <= 0)
      half.faces.push_back(f);
  half = remove_unreferenced_vertices(half);
  EXPECT_NEAR(surface_area(half), 0.5, 1e-5);
  MeshMetricsOptions options;
  options.samples = 50000;
  const MeshMetrics m = reconstruction_metrics(half, plane, options);
  EXPECT_LT(m.accuracy, 0.003);
  // Points of the missing half lie within 5 cm of the kept half only in a 5 cm strip.
  EXPECT_NEAR(m.completion_ratio, 0.55, 0.01);
  // Mean distance across the missing half: 0.5 * (0.25 m) plus the sampling floor.
  EXPECT_NEAR(m.completion, 0.125, 0.005);
}

TEST(MeshMetrics, DepthL1OfOffsetAndMissingSurfaces) {
  Intrinsics k{64, 48, 50, 50, 31.5, 23.5};
  const Mesh plane = test::square(8.0f, 4, 2.0f);
  const Mesh offset = transformed(plane, Eigen::Isometry3f(Eigen::Translation3f(0, 0, 0.01f)));
  std::vector<Eigen::Isometry3d> views = {Eigen::Isometry3d::Identity(),
                                          Eigen::Isometry3d(Eigen::Translation3d(0.1, -0.05, 0.2))};
  const DepthL1 shifted = depth_l1(offset, plane, views, k);
  EXPECT_NEAR(shifted.all, 0.01, 1e-5);
  EXPECT_NEAR(shifted.covered, 0.01, 1e-5);
  EXPECT_EQ(shifted.missing_fraction, 0.0);
  EXPECT_EQ(depth_l1(plane, plane, views, k).all, 0.0);
  // An empty reconstruction misses every pixel: the error is the mean GT depth.
  Mesh nothing;
  const DepthL1 empty = depth_l1(nothing, plane, {Eigen::Isometry3d::Identity()}, k);
  EXPECT_NEAR(empty.all, 2.0, 1e-5);
  EXPECT_EQ(empty.covered, 0.0);
  EXPECT_EQ(empty.missing_fraction, 1.0);
  // The shifted plane without its faces left of the optical axis: holes and surface error apart.
  Mesh right_half = offset;
  right_half.faces.clear();
  for (const Eigen::Vector3i& f : offset.faces)
    if (offset.vertices[f[0]].x() >= 0 && offset.vertices[f[1]].x() >= 0 && offset.vertices[f[2]].x() >= 0)
      right_half.faces.push_back(f);
  const DepthL1 half = depth_l1(right_half, plane, {Eigen::Isometry3d::Identity()}, k);
  EXPECT_NEAR(half.covered, 0.01, 1e-5);
  EXPECT_NEAR(half.missing_fraction, 0.5, 0.03);
  EXPECT_NEAR(half.all, half.missing_fraction * 2.0 + (1 - half.missing_fraction) * 0.01, 1e-4);
  Eigen::Isometry3d away = Eigen::Isometry3d::Identity();
  away.linear() = Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_THROW(depth_l1(plane, plane, {away}, k), std::invalid_argument);
}

TEST(MeshMetrics, RejectsMeshesWithoutArea) {
  Mesh empty;
  const Mesh plane = test::square(1.0f, 2, 0.0f);
  EXPECT_THROW(reconstruction_metrics(empty, plane), std::invalid_argument);
  EXPECT_THROW(reconstruction_metrics(plane, empty), std::invalid_argument);
  Mesh broken = plane;
  broken.faces.push_back({0, 1, 99});
  EXPECT_THROW(reconstruction_metrics(broken, plane), std::invalid_argument);
}

}  // namespace
}  // namespace slaim::eval
