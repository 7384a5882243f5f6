#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <random>

#include "support/render_reference.hpp"
#include "slaim/render/renderer.hpp"
#include "slaim/slam/se3.hpp"
#include "support/gpu_test.hpp"

namespace slaim::render {
namespace {

using slam::exp_so3;

using test::GpuTest;

struct Scene {
  Intrinsics intrinsics{48, 40, 40.0, 40.0, 23.5, 19.5};
  SceneBox box;  // [-1, 1]^3
  Frame frame;
  std::vector<loss::ImageLevel> pyramid;
  Scene(uint32_t seed) {
    frame.intrinsics = intrinsics;
    std::mt19937 rng(seed);
    frame.rgb.resize(48 * 40 * 3);
    for (auto& c : frame.rgb) c = rng() % 256;
    frame.depth.resize(48 * 40);
    for (auto& d : frame.depth) d = rng() % 9 == 0 ? 0.0f : 0.12f + (rng() % 1000) * 1e-4f;
    pyramid = loss::build_pyramid(frame, 2);
  }
};

RenderOptions small_render() {
  RenderOptions o;
  o.max_samples_per_ray = 48;
  o.grid_resolution = 32;
  return o;
}

// Everything a test needs to run phase 1 with a known pose and a full occupancy grid.
struct Harness {
  Scene scene{1};
  RenderOptions render = small_render();
  loss::LossOptions loss;
  Renderer renderer;
  OccupancyGrid occupancy;
  gpu::Buffer offsets, offset_grads;
  loss::PatchBatch batch;
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  std::vector<float> pose_offsets{0.02f, -0.03f, 0.01f, 0.05f, -0.02f, 0.03f};

  Harness(gpu::Context& ctx, uint32_t level, uint32_t patches, loss::LossOptions loss_options = {},
          RenderOptions render_options = small_render())
      : render(render_options),
        loss(loss_options),
        renderer(ctx, render, loss, scene.box, 2048, 2, 2),
        occupancy(ctx, render.grid_resolution),
        offsets(ctx, 12 * sizeof(float), "pose offsets"),
        offset_grads(ctx, 12 * sizeof(float), "pose offset gradients") {
    std::mt19937 rng(9);
    batch = loss::sample_patches({&scene.pyramid}, level, {patches}, rng);
    base.linear() = exp_so3({0.1, -0.2, 0.05});
    base.translation() = Eigen::Vector3d(0.1, -0.05, -0.2);
    gpu::Recorder upload(ctx);
    upload.begin();
    renderer.set_batch(upload, batch, scene.intrinsics);
    upload.submit_and_wait();
    renderer.set_base_pose(0, base);
    std::vector<float> all(12, 0.0f);
    std::copy(pose_offsets.begin(), pose_offsets.end(), all.begin());
    offsets.upload(all);
    occupancy.fill();
    occupancy.upload();
  }
  Eigen::Isometry3d effective_pose() const {
    Eigen::Vector3d omega(pose_offsets[0], pose_offsets[1], pose_offsets[2]);
    Eigen::Isometry3d pose;
    pose.linear() = exp_so3(omega) * base.linear();
    pose.translation() = base.translation() + Eigen::Vector3d(pose_offsets[3], pose_offsets[4], pose_offsets[5]);
    return pose;
  }
  void run_phase1(gpu::Context& ctx) {
    gpu::Recorder recorder(ctx);
    recorder.begin();
    renderer.record_rays_and_samples(recorder, offsets, occupancy);
    recorder.submit_and_wait();
  }
};

TEST_F(GpuTest, PosesComposeAsExpOfOffsetTimesBase) {
  Harness h(ctx(), 0, 16);
  h.run_phase1(ctx());
  auto states = h.renderer.pose_state_buffer().download<float>(0, 24);
  Eigen::Isometry3d expected = h.effective_pose();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(states[4 * i + j], expected.linear()(i, j), 1e-6);
    EXPECT_NEAR(states[4 * i + 3], expected.translation()(i), 1e-6);
  }
  // Left Jacobian: Exp(w + e) ~ Exp(J_l e) Exp(w), checked by differences of Exp.
  Eigen::Vector3d w(h.pose_offsets[0], h.pose_offsets[1], h.pose_offsets[2]);
  for (int c = 0; c < 3; ++c) {
    Eigen::Vector3d e = Eigen::Vector3d::Unit(c) * 1e-6;
    Eigen::Matrix3d delta = (exp_so3(w + e) * exp_so3(w).transpose() - exp_so3(w - e) * exp_so3(w).transpose()) / 2e-6;
    Eigen::Vector3d column(delta(2, 1), delta(0, 2), delta(1, 0));
    for (int r = 0; r < 3; ++r) EXPECT_NEAR(states[12 + 4 * r + c], column(r), 1e-5);
  }
}

struct MarchOutput {
  std::vector<uint32_t> offsets;
  std::vector<float> samples, dt;
  bool operator==(const MarchOutput&) const = default;
};

MarchOutput run_march(Harness& h, gpu::Context& ctx) {
  h.run_phase1(ctx);
  uint32_t rays = h.batch.ray_count();
  MarchOutput out;
  out.offsets = h.renderer.offsets_buffer().download<uint32_t>(0, rays + 1);
  out.samples = h.renderer.sample_positions().buffer->download<float>(0, size_t(out.offsets[rays]) * 4);
  out.dt = h.renderer.sample_dt().buffer->download<float>(0, out.offsets[rays]);
  return out;
}

// Sparse occupancy in clusters around some of the given samples, so that whole coarse cells
// are empty and rays still meet occupied ones.
void carve_clusters(OccupancyGrid& grid, uint32_t seed, const std::vector<float>& samples) {
  std::mt19937 rng(seed);
  const uint32_t r = grid.resolution();
  grid.clear();
  for (int cluster = 0; cluster < 8; ++cluster) {
    size_t s = rng() % (samples.size() / 4);
    auto corner = [&](int a) { return uint32_t(std::clamp(int(samples[4 * s + a] * r) - 2, 0, int(r) - 1)); };
    uint32_t cx = corner(0), cy = corner(1), cz = corner(2);
    for (int i = 0; i < 300; ++i) {
      auto near = [&](uint32_t c) { return std::min<uint32_t>(r - 1, c + rng() % 6); };
      uint32_t x = near(cx), y = near(cy), z = near(cz);
      grid.mark_cell(x, y, z);
    }
  }
  grid.upload();
}

// The unit-cube ray of request r as render_rays builds it, in double.
void host_ray(const Harness& h, uint32_t r, Eigen::Vector3d& o, Eigen::Vector3d& d, double& z0, double& z1) {
  Eigen::Isometry3d pose = h.effective_pose();
  const Intrinsics& k = h.scene.intrinsics;
  double u = h.batch.requests[4 * r], v = h.batch.requests[4 * r + 1];
  d = pose.linear() * Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0) / h.scene.box.side();
  o = h.scene.box.to_unit(pose.translation());
  z0 = h.render.z_near, z1 = h.render.z_far;
  double measured = h.batch.requests[4 * r + 3];
  if (measured > 0 && h.render.depth_band > 0) {
    z0 = std::max(z0, measured - double(h.render.depth_band));
    z1 = std::min(z1, measured + double(h.render.depth_band));
  } else if (measured > 0 && h.render.depth_band_behind > 0) {
    z1 = std::min(z1, measured + double(h.render.depth_band_behind));
  }
  for (int a = 0; a < 3; ++a) {
    double t0 = -o[a] / d[a], t1 = (1 - o[a]) / d[a];
    z0 = std::max(z0, std::min(t0, t1));
    z1 = std::min(z1, std::max(t0, t1));
  }
}

// Against the double walk of the reference: a float and a double walk may disagree where a
// sample sits on a cell face, so a few rays may differ in their count. A guided sample's dt is a
// product rounded to float, so dt agrees to `tolerance` relative (fixed steps exactly); cone
// steps accumulate their depth step by step, in float on the device, and pass a larger
// tolerance, which also bounds their positions (else 2e-5).
void expect_march_matches_reference(Harness& h, const MarchOutput& got, size_t min_total, double tolerance = 1e-6) {
  uint32_t rays = h.batch.ray_count();
  size_t mismatches = 0;
  for (uint32_t r = 0; r < rays; ++r) {
    Eigen::Vector3d o, d;
    double z0, z1;
    host_ray(h, r, o, d, z0, z1);
    auto expected = reference::march(o, d, z0, z1, h.batch.requests[4 * r + 3], h.occupancy.host_bits(), h.render);
    uint32_t count = got.offsets[r + 1] - got.offsets[r];
    // Also at a guided band's edge, where a sample may fall in the other segment.
    bool same_steps = count == expected.size();
    for (uint32_t s = 0; same_steps && s < count; ++s) {
      const float dt = got.dt[got.offsets[r] + s];
      same_steps = std::abs(dt - expected[s].dt) <= tolerance * expected[s].dt;
    }
    if (!same_steps) {
      ++mismatches;
      continue;
    }
    for (uint32_t s = 0; s < count; ++s) {
      size_t i = got.offsets[r] + s;
      const double position_tolerance = std::max(2e-5, tolerance);
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(got.samples[4 * i + c], expected[s].x[c], position_tolerance) << r << " " << s;
      ASSERT_NEAR(got.samples[4 * i + 3], expected[s].z, position_tolerance) << r << " " << s;
    }
  }
  EXPECT_LE(mismatches, rays / 50);
  EXPECT_GT(got.offsets[rays], min_total);
  EXPECT_EQ(h.renderer.sample_count().buffer->download<uint32_t>(0, 1)[0], got.offsets[rays]);
}

// Two thirds of the cells occupied, so that occupancy matters.
void carve_every_third_cell(OccupancyGrid& grid) {
  const uint32_t r = grid.resolution();
  grid.clear();
  for (uint32_t z = 0; z < r; ++z)
    for (uint32_t y = 0; y < r; ++y)
      for (uint32_t x = 0; x < r; ++x)
        if ((x + y + z) % 3 != 0) grid.mark_cell(x, y, z);
  grid.upload();
}

TEST_F(GpuTest, MarchingMatchesAHostWalkAndCompacts) {
  Harness h(ctx(), 0, 64);
  carve_every_third_cell(h.occupancy);
  expect_march_matches_reference(h, run_march(h, ctx()), h.batch.ray_count() * 10u);
}

RenderOptions guided_render() {
  RenderOptions o = small_render();
  o.guided_samples = 16;
  o.fine_band = 0.02f;
  o.max_samples_per_ray = 96;
  return o;
}

// The whole ray from a near plane close to the camera, with cone steps of all three kinds on this
// small cube: the smallest step near the camera, growing steps, the largest far away.
RenderOptions cone_render() {
  RenderOptions o = guided_render();
  o.depth_band = 0.0f;
  o.z_near = 0.01f;
  o.cone_angle = 0.15f;
  return o;
}

// Samples of ray r within fine_band of its measured depth.
size_t guided_count(const Harness& h, const MarchOutput& got, uint32_t r) {
  const double measured = h.batch.requests[4 * r + 3];
  size_t count = 0;
  for (uint32_t k = got.offsets[r]; k < got.offsets[r + 1]; ++k)
    count += measured > 0 && std::abs(got.samples[4 * k + 3] - measured) < h.render.fine_band;
  return count;
}

TEST_F(GpuTest, GuidedSamplesNearTheMeasuredDepthMatchTheHostWalk) {
  Harness h(ctx(), 0, 64, {}, guided_render());
  MarchOutput got = run_march(h, ctx());
  expect_march_matches_reference(h, got, h.batch.ray_count() * 10u);
  // Every cell is occupied and every band lies inside its ray: each ray with a measured depth
  // has all its guided samples, each carrying the band's spacing as its dt.
  size_t measured_rays = 0;
  for (uint32_t r = 0; r < h.batch.ray_count(); ++r) {
    if (!(h.batch.requests[4 * r + 3] > 0)) continue;
    ++measured_rays;
    EXPECT_EQ(guided_count(h, got, r), h.render.guided_samples) << r;
  }
  EXPECT_GT(measured_rays, h.batch.ray_count() / 2);
}

TEST_F(GpuTest, ConeStepsGrowWithDistanceAndMatchTheHostWalk) {
  Harness h(ctx(), 0, 64, {}, cone_render());
  carve_every_third_cell(h.occupancy);
  MarchOutput got = run_march(h, ctx());
  expect_march_matches_reference(h, got, h.batch.ray_count() * 10u, 1e-5);
  const float max_step = h.render.max_cone_step();
  size_t smallest = 0, largest = 0, growing = 0;
  for (uint32_t r = 0; r < h.batch.ray_count(); ++r) {
    Eigen::Vector3d o, d;
    double z0, z1;
    host_ray(h, r, o, d, z0, z1);
    for (uint32_t k = got.offsets[r]; k < got.offsets[r + 1]; ++k) {
      const double z = got.samples[4 * k + 3], dt = got.dt[k];
      if (std::abs(z - h.batch.requests[4 * r + 3]) < h.render.fine_band) continue;
      smallest += dt == h.render.step;
      largest += dt == max_step;
      growing += dt > h.render.step && dt < max_step;
      // The cone's step at the start of the sample's interval, half a step before it.
      const double start = (z - 0.5 * dt / d.norm()) * d.norm();
      ASSERT_NEAR(dt, std::clamp(start * h.render.cone_angle, double(h.render.step), double(max_step)), 1e-4 * dt)
          << r << " " << k;
    }
  }
  EXPECT_GT(smallest, 0u);
  EXPECT_GT(growing, smallest);
  EXPECT_GT(largest, 0u);
}

// The whole ray in front of the measured depth, a band behind it: rays with a depth end there (and
// keep their guided samples), rays without one march to the far end, as the host walk does.
TEST_F(GpuTest, WholeRaysEndABandBehindTheirMeasuredDepth) {
  RenderOptions options = cone_render();
  options.depth_band_behind = 0.05f;
  Harness h(ctx(), 0, 64, {}, options);
  carve_every_third_cell(h.occupancy);
  MarchOutput got = run_march(h, ctx());
  expect_march_matches_reference(h, got, h.batch.ray_count() * 10u, 1e-5);
  Harness whole(ctx(), 0, 64, {}, cone_render());
  carve_every_third_cell(whole.occupancy);
  MarchOutput all = run_march(whole, ctx());
  size_t measured_rays = 0, shortened = 0;
  for (uint32_t r = 0; r < h.batch.ray_count(); ++r) {
    const double measured = h.batch.requests[4 * r + 3];
    const uint32_t count = got.offsets[r + 1] - got.offsets[r], whole_count = all.offsets[r + 1] - all.offsets[r];
    if (!(measured > 0)) {
      EXPECT_EQ(count, whole_count) << "ray " << r << " has no depth: the whole ray";
      continue;
    }
    ++measured_rays;
    shortened += count < whole_count;
    for (uint32_t k = got.offsets[r]; k < got.offsets[r + 1]; ++k)
      ASSERT_LE(got.samples[4 * k + 3], measured + options.depth_band_behind + 1e-5) << r << " " << k;
    EXPECT_EQ(guided_count(h, got, r), guided_count(whole, all, r)) << r;
  }
  EXPECT_GT(measured_rays, h.batch.ray_count() / 2);
  EXPECT_GT(shortened, measured_rays / 2);
}

// The ray begins inside occupied cells, and the steps before the band would use up the budget:
// the guided samples are reserved, so every measured ray still has all of them.
TEST_F(GpuTest, GuidedSamplesAreReservedWhenTheBudgetRunsOutEarly) {
  for (float cone : {0.0f, 0.15f}) {
    RenderOptions options = cone_render();
    options.cone_angle = cone;
    options.max_samples_per_ray = 24;
    Harness h(ctx(), 0, 64, {}, options);  // every cell occupied
    MarchOutput got = run_march(h, ctx());
    expect_march_matches_reference(h, got, 0, cone > 0 ? 1e-5 : 1e-6);
    size_t measured_rays = 0;
    for (uint32_t r = 0; r < h.batch.ray_count(); ++r) {
      const uint32_t count = got.offsets[r + 1] - got.offsets[r];
      EXPECT_EQ(count, options.max_samples_per_ray) << r;
      Eigen::Vector3d o, d;
      double z0, z1;
      host_ray(h, r, o, d, z0, z1);
      EXPECT_NEAR(got.samples[4 * got.offsets[r] + 3], z0 + 0.5 * h.render.step / d.norm(), 1e-5) << r;
      if (!(h.batch.requests[4 * r + 3] > 0)) continue;
      ++measured_rays;
      EXPECT_EQ(guided_count(h, got, r), options.guided_samples) << r;
      // Nothing after the band: the budget is spent.
      EXPECT_LT(got.samples[4 * (got.offsets[r + 1] - 1) + 3], h.batch.requests[4 * r + 3] + h.render.fine_band) << r;
    }
    EXPECT_GT(measured_rays, h.batch.ray_count() / 2);
  }
}

// The coarse level only skips steps in empty coarse cells: the samples are the same bits.
TEST_F(GpuTest, CoarseSkipLeavesTheSamplesUnchanged) {
  for (RenderOptions options : {small_render(), guided_render(), cone_render()}) {
    Harness full(ctx(), 0, 64, {}, options);
    const std::vector<float> everywhere = run_march(full, ctx()).samples;
    for (uint32_t seed : {1u, 2u, 3u}) {
      options.coarse_skip = false;
      Harness plain(ctx(), 0, 64, {}, options);
      carve_clusters(plain.occupancy, seed, everywhere);
      MarchOutput without = run_march(plain, ctx());
      options.coarse_skip = true;
      Harness skipping(ctx(), 0, 64, {}, options);
      carve_clusters(skipping.occupancy, seed, everywhere);
      ASSERT_NE(skipping.occupancy.coarse_block(), 0u);
      auto coarse = coarse_occupancy(skipping.occupancy.host_bits(), 32, 8);
      ASSERT_LT(std::popcount(coarse[0]) + std::popcount(coarse[1]), 64);  // some coarse cells are empty
      MarchOutput with = run_march(skipping, ctx());
      EXPECT_GT(with.offsets.back(), 0u);
      EXPECT_TRUE(with == without) << "seed " << seed << ": " << with.offsets.back() << " vs " << without.offsets.back();
      expect_march_matches_reference(skipping, with, 0, options.cone_angle > 0 ? 1e-5 : 1e-6);
    }
  }
}

TEST_F(GpuTest, SampleCountBindsAsAKernelInput) {
  // Fields size their dispatches from sample_count(); binding it must be valid usage
  // (the fixture fails on any validation message).
  Harness h(ctx(), 1, 7);  // 175 rays: the total would sit at an unaligned offset of the offsets
  h.run_phase1(ctx());
  gpu::Buffer args(ctx(), 16, "args");
  gpu::Primitives primitives(ctx());
  gpu::Recorder recorder(ctx());
  recorder.begin();
  primitives.dispatch_args(recorder, h.renderer.sample_count(), 0, 64, args);
  recorder.submit_and_wait();
  uint32_t total = h.renderer.offsets_buffer().download<uint32_t>(h.batch.ray_count(), 1)[0];
  EXPECT_EQ(args.download<uint32_t>(0, 1)[0], (total + 63) / 64);
}

std::vector<reference::Ray> random_field(Harness& h, std::mt19937& rng) {
  uint32_t rays = h.batch.ray_count();
  auto offsets = h.renderer.offsets_buffer().download<uint32_t>(0, rays + 1);
  auto samples = h.renderer.sample_positions().buffer->download<float>(0, size_t(offsets[rays]) * 4);
  auto dt = h.renderer.sample_dt().buffer->download<float>(0, offsets[rays]);
  std::vector<float> density(offsets[rays]), rgb(size_t(offsets[rays]) * 4);
  std::uniform_real_distribution<float> sigma(0.0f, 150.0f), colour(0.0f, 1.0f);
  std::vector<reference::Ray> out(rays);
  for (uint32_t r = 0; r < rays; ++r) {
    out[r].measured_depth = h.batch.requests[4 * r + 3];
    for (uint32_t k = offsets[r]; k < offsets[r + 1]; ++k) {
      density[k] = sigma(rng);
      for (int c = 0; c < 3; ++c) rgb[4 * k + c] = colour(rng);
      out[r].z.push_back(samples[4 * k + 3]);
      out[r].dt.push_back(dt[k]);
      out[r].density.push_back(density[k]);
      out[r].rgb.emplace_back(rgb[4 * k], rgb[4 * k + 1], rgb[4 * k + 2]);
    }
  }
  h.renderer.density_buffer().upload(density);
  h.renderer.rgb_buffer().upload(rgb);
  return out;
}

class LossChain : public GpuTest,
                  public ::testing::WithParamInterface<std::tuple<uint32_t, loss::TerminationTarget, bool, loss::DepthReduce>> {};

TEST_P(LossChain, GpuMatchesTheDoubleReference) {
  auto [level, target, whole_ray, depth_reduce] = GetParam();
  loss::LossOptions options;
  options.target = target;
  options.depth_reduce = depth_reduce;
  Harness h(ctx(), level, level == 0 ? 200 : level == 1 ? 24 : 4, options, whole_ray ? cone_render() : small_render());
  // On this small image the patches of levels 1 and 2 overlap: the reference sees the shared layout.
  if (level > 0) ASSERT_TRUE(h.renderer.shares_rays());
  h.run_phase1(ctx());
  std::mt19937 rng(4);
  auto rays = random_field(h, rng);
  gpu::Recorder recorder(ctx());
  recorder.begin();
  h.renderer.record_loss_and_backward(recorder);
  recorder.submit_and_wait();
  reference::Result expected = reference::evaluate(rays, h.batch, h.render, h.loss);
  loss::LossValues got = h.renderer.read_losses();
  EXPECT_NEAR(got.rgb, expected.loss.rgb, 1e-4 * std::max(1.0, expected.loss.rgb));
  EXPECT_NEAR(got.depth, expected.loss.depth, 1e-4 * std::max(1.0, expected.loss.depth));
  EXPECT_NEAR(got.kl, expected.loss.kl, 2e-4 * std::max(1.0, expected.loss.kl));
  if (target != loss::TerminationTarget::None) EXPECT_GT(expected.loss.kl, 0.0);

  uint32_t n = h.batch.ray_count();
  auto offsets = h.renderer.offsets_buffer().download<uint32_t>(0, n + 1);
  auto grad_density = h.renderer.grad_density().buffer->download<float>(0, offsets[n]);
  auto grad_rgb = h.renderer.grad_rgb().buffer->download<float>(0, size_t(offsets[n]) * 4);
  double scale = 0;
  for (const auto& ray : expected.grad_density)
    for (double g : ray) scale = std::max(scale, std::abs(g));
  ASSERT_GT(scale, 0);
  for (uint32_t r = 0; r < n; ++r)
    for (uint32_t k = 0; k < offsets[r + 1] - offsets[r]; ++k) {
      ASSERT_NEAR(grad_density[offsets[r] + k], expected.grad_density[r][k], 1e-3 * scale) << r << " " << k;
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(grad_rgb[4 * (offsets[r] + k) + c], expected.grad_rgb[r][k][c], 1e-5) << r << " " << k;
    }
}

INSTANTIATE_TEST_SUITE_P(LevelsAndTargets, LossChain,
                         ::testing::Values(std::make_tuple(0u, loss::TerminationTarget::Sech2, false, loss::DepthReduce::Median),
                                           std::make_tuple(1u, loss::TerminationTarget::Sech2, false, loss::DepthReduce::Median),
                                           std::make_tuple(2u, loss::TerminationTarget::Gaussian, false, loss::DepthReduce::Median),
                                           std::make_tuple(1u, loss::TerminationTarget::None, false, loss::DepthReduce::Median),
                                           std::make_tuple(0u, loss::TerminationTarget::Sech2, true, loss::DepthReduce::Median),
                                           std::make_tuple(1u, loss::TerminationTarget::Gaussian, true, loss::DepthReduce::Median),
                                           std::make_tuple(1u, loss::TerminationTarget::Sech2, false, loss::DepthReduce::Gaussian),
                                           std::make_tuple(2u, loss::TerminationTarget::None, true, loss::DepthReduce::Gaussian)));

TEST_F(GpuTest, TermWeightsScaleTheirLossesAndEachSlotKeepsItsIteration) {
  Harness h(ctx(), 1, 24);
  h.run_phase1(ctx());
  std::mt19937 rng(4);
  random_field(h, rng);
  gpu::Recorder recorder(ctx());
  recorder.begin();
  h.renderer.record_loss_and_backward(recorder, 0);
  h.renderer.set_term_weights(0.5f, 2.0f, 0.0f);
  h.renderer.record_loss_and_backward(recorder, 1);
  h.renderer.set_term_weights(1.0f, 1.0f, h.loss.lambda_kl);
  recorder.submit_and_wait();
  const std::vector<loss::LossValues> slots = h.renderer.read_losses_of_slots(2);
  ASSERT_EQ(slots.size(), 2u);
  ASSERT_GT(slots[0].rgb, 0.0);
  ASSERT_GT(slots[0].depth, 0.0);
  ASSERT_GT(slots[0].kl, 0.0);
  EXPECT_NEAR(slots[1].rgb, 0.5 * slots[0].rgb, 1e-6 * slots[0].rgb);
  EXPECT_NEAR(slots[1].depth, 2.0 * slots[0].depth, 1e-6 * slots[0].depth);
  EXPECT_EQ(slots[1].kl, 0.0);
  EXPECT_EQ(h.renderer.read_losses(1).depth, slots[1].depth);
  EXPECT_THROW(h.renderer.read_losses(h.renderer.loss_slots()), std::out_of_range);
}

TEST(ReferenceLoss, GradientsMatchCentralDifferences) {
  // A small batch at level 1 with hand-made rays: the double reference against its own
  // central differences, for density and colour of every sample.
  loss::PatchBatch batch;
  batch.level = 1;
  batch.side = 5;
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<reference::Ray> rays(2 * 25);
  for (uint32_t p = 0; p < 2; ++p) {
    batch.targets.insert(batch.targets.end(), {0.3f, 0.6f, 0.2f, 1.02f});
    ++batch.valid_depth_patches;
  }
  for (auto& ray : rays) {
    ray.measured_depth = u01(rng) < 0.2 ? 0.0 : 0.98 + 0.06 * u01(rng);
    batch.requests.insert(batch.requests.end(), {0, 0, 0, float(ray.measured_depth)});
    if (ray.measured_depth > 0) ++batch.valid_depth_rays;
    // Steps growing with distance (cone), then guided samples around the measured depth, then
    // steps again, as the marcher lays them out.
    for (int k = 0; k < 30; ++k) {
      ray.dt.push_back(k < 10 ? 0.01 * std::pow(1.05, k) : k >= 24 ? 0.016 : 0.0025);
      ray.z.push_back(0.9 + 0.007 * k);
      ray.density.push_back(40 * u01(rng) + (k > 12 ? 200.0 : 0.0));
      ray.rgb.emplace_back(u01(rng), u01(rng), u01(rng));
    }
  }
  RenderOptions render;
  render.step = 0.01f;
  for (auto [target, depth_reduce] : {std::pair{loss::TerminationTarget::Sech2, loss::DepthReduce::Median},
                                      std::pair{loss::TerminationTarget::Gaussian, loss::DepthReduce::Median},
                                      std::pair{loss::TerminationTarget::Sech2, loss::DepthReduce::Gaussian}}) {
    loss::LossOptions options;
    options.target = target;
    options.depth_reduce = depth_reduce;
    options.sigma = 0.02;
    options.sharpness = 2000;
    auto base = reference::evaluate(rays, batch, render, options);
    auto total = [&](const std::vector<reference::Ray>& r) { return reference::evaluate(r, batch, render, options).loss.total(); };
    for (size_t r = 0; r < rays.size(); r += 7) {
      for (size_t k = 0; k < rays[r].z.size(); k += 3) {
        auto plus = rays, minus = rays;
        double h = 1e-5 * std::max(1.0, rays[r].density[k]);
        plus[r].density[k] += h;
        minus[r].density[k] -= h;
        double fd = (total(plus) - total(minus)) / (2 * h);
        EXPECT_NEAR(base.grad_density[r][k], fd, 1e-5 + 1e-4 * std::abs(fd)) << r << " " << k;
        plus = rays, minus = rays;
        plus[r].rgb[k].x() += 1e-6;
        minus[r].rgb[k].x() -= 1e-6;
        fd = (total(plus) - total(minus)) / 2e-6;
        EXPECT_NEAR(base.grad_rgb[r][k].x(), fd, 1e-7 + 1e-5 * std::abs(fd)) << r << " " << k;
      }
    }
  }
}

TEST_F(GpuTest, PoseGradientsFollowTheChainRule) {
  Harness h(ctx(), 0, 64);
  h.run_phase1(ctx());
  uint32_t rays = h.batch.ray_count();
  auto offsets = h.renderer.offsets_buffer().download<uint32_t>(0, rays + 1);
  auto samples = h.renderer.sample_positions().buffer->download<float>(0, size_t(offsets[rays]) * 4);
  std::mt19937 rng(6);
  std::uniform_real_distribution<float> g(-1.0f, 1.0f);
  std::vector<float> position_grad(size_t(offsets[rays]) * 4);
  for (auto& v : position_grad) v = g(rng);
  h.renderer.position_gradient_buffer().upload(position_grad);
  h.offset_grads.upload(std::vector<float>(12, 0.5f));  // accumulates on top
  gpu::Recorder recorder(ctx());
  recorder.begin();
  h.renderer.record_pose_gradients(recorder, h.offset_grads);
  recorder.submit_and_wait();
  auto got = h.offset_grads.download<float>();

  // Host: the loss is linear in sample positions with these gradients; differentiate it
  // through x = o + z R d_c numerically in the six offsets.
  const Intrinsics& k = h.scene.intrinsics;
  auto linear_loss = [&](const std::vector<float>& offset) {
    Eigen::Vector3d omega(offset[0], offset[1], offset[2]), tau(offset[3], offset[4], offset[5]);
    Eigen::Matrix3d rotation = exp_so3(omega) * h.base.linear();
    Eigen::Vector3d origin = h.base.translation() + tau;
    double sum = 0;
    for (uint32_t r = 0; r < rays; ++r) {
      Eigen::Vector3d d = rotation * Eigen::Vector3d((h.batch.requests[4 * r] - k.cx) / k.fx,
                                                    (h.batch.requests[4 * r + 1] - k.cy) / k.fy, 1.0);
      for (uint32_t s = offsets[r]; s < offsets[r + 1]; ++s) {
        Eigen::Vector3d x = h.scene.box.to_unit(origin + samples[4 * s + 3] * d);
        sum += x.dot(Eigen::Vector3d(position_grad[4 * s], position_grad[4 * s + 1], position_grad[4 * s + 2]));
      }
    }
    return sum;
  };
  double magnitude = 0;
  for (int c = 0; c < 6; ++c) {
    auto plus = h.pose_offsets, minus = h.pose_offsets;
    plus[c] += 1e-4f;
    minus[c] -= 1e-4f;
    double fd = (linear_loss(plus) - linear_loss(minus)) / (double(plus[c]) - double(minus[c]));
    magnitude = std::max(magnitude, std::abs(fd));
    EXPECT_NEAR(got[c] - 0.5, fd, 2e-3 * std::max(1.0, std::abs(fd))) << "component " << c;
    EXPECT_FLOAT_EQ(got[6 + c], 0.5f) << "slot 1 has no rays";
  }
  EXPECT_GT(magnitude, 1.0);
}

}  // namespace
}  // namespace slaim::render
