#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>
#include <string>

#include "field/field_test_support.hpp"
#include "slaim/field/parameter_store.hpp"
#include "slaim/loss/device_pyramid.hpp"
#include "slaim/render/field_iteration.hpp"
#include "support/render_reference.hpp"
#include "slaim/slam/se3.hpp"
#include "support/gpu_test.hpp"

namespace slaim::render {
namespace {

using slam::exp_so3;
using test::GpuTest;

const field::ParameterGroup kPoses{"poses"};

// One whole iteration (rays, field, losses, field and pose gradients) on a batch.
struct IterationOutput {
  loss::LossValues loss;
  std::vector<float> colour, cells;  // per ray
  std::vector<uint32_t> offsets;
  std::vector<float> grad_density, grad_rgb, samples;
  std::map<std::string_view, std::vector<float>> field_gradients;
  std::vector<float> pose_gradients;
};

struct SharedRig {
  Intrinsics intrinsics{48, 40, 40.0, 40.0, 23.5, 19.5};
  Frame frame;
  std::vector<loss::ImageLevel> pyramid;
  field::ParameterStore store;
  field::NeuralField field;
  RenderOptions render;
  loss::LossOptions loss;
  Renderer renderer;
  OccupancyGrid occupancy;
  FieldIteration iteration;
  gpu::Recorder recorder;

  static RenderOptions render_options() {
    RenderOptions o;
    o.max_samples_per_ray = 40;
    o.grid_resolution = 32;
    return o;
  }
  static loss::LossOptions loss_options() {
    loss::LossOptions o;
    o.sharpness = 2000;
    return o;
  }

  explicit SharedRig(gpu::Context& ctx)
      : store(ctx),
        field(ctx, field::test::small_config(), store),
        render(render_options()),
        loss(loss_options()),
        renderer(ctx, render, loss, SceneBox{}, 2048, 2, 1, 4096),
        occupancy(ctx, render.grid_resolution),
        iteration(renderer, field),
        recorder(ctx) {
    std::mt19937 rng(11);
    frame.intrinsics = intrinsics;
    frame.rgb.resize(48 * 40 * 3);
    for (auto& c : frame.rgb) c = rng() % 256;
    frame.depth.resize(48 * 40);
    for (auto& d : frame.depth) d = rng() % 9 == 0 ? 0.0f : 0.12f + (rng() % 1000) * 1e-4f;
    pyramid = loss::build_pyramid(frame, 2);
    std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
    auto table = store.download(field::kHashGrid);
    for (float& v : table) v = uniform(rng);
    store.upload(field::kHashGrid, table);
    const std::vector<float> offsets{0.01f, -0.02f, 0.015f, 0.03f, -0.01f, 0.02f,
                                     -0.01f, 0.02f, 0.01f, -0.02f, 0.01f, 0.03f};
    store.add_group(kPoses, offsets);
    Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
    base.linear() = exp_so3({0.1, -0.2, 0.05});
    base.translation() = Eigen::Vector3d(0.1, -0.05, -0.2);
    renderer.set_base_pose(0, base);
    base.linear() = exp_so3({-0.05, 0.1, 0.02});
    base.translation() = Eigen::Vector3d(-0.05, 0.05, -0.15);
    renderer.set_base_pose(1, base);
    occupancy.fill();
    occupancy.upload();
  }

  IterationOutput run(const loss::PatchBatch& batch) {
    return run_with([&] { renderer.set_batch(recorder, batch, intrinsics); });
  }

  // The iteration on the batch that `set_batch` records.
  template <class SetBatch>
  IterationOutput run_with(SetBatch&& set_batch) {
    recorder.begin();
    set_batch();
    store.record_zero_gradients(recorder);
    iteration.record(recorder, store.parameters(kPoses), occupancy, field::ParameterGradients::compute,
                     store.gradients(kPoses));
    recorder.submit_and_wait();
    IterationOutput out;
    const uint32_t n = renderer.ray_count();
    out.loss = renderer.read_losses();
    out.colour = renderer.ray_colour_buffer().download<float>(0, size_t(n) * 4);
    out.cells = renderer.depth_cell_buffer().download<float>(0, size_t(n) * 4);
    out.offsets = renderer.offsets_buffer().download<uint32_t>(0, n + 1);
    out.grad_density = renderer.grad_density().buffer->download<float>(0, out.offsets[n]);
    out.samples = renderer.sample_positions().buffer->download<float>(0, size_t(out.offsets[n]) * 4);
    out.grad_rgb = renderer.grad_rgb().buffer->download<float>(0, size_t(out.offsets[n]) * 4);
    for (field::ParameterGroup group : field::kFieldGroups)
      out.field_gradients[group.name()] = store.download_gradients(group);
    out.pose_gradients = store.download_gradients(kPoses);
    return out;
  }
};

double max_abs(const std::vector<float>& values) {
  double m = 0;
  for (float v : values) m = std::max(m, double(std::abs(v)));
  return m;
}

void expect_relative(double got, double expected, double tolerance, const std::string& what) {
  EXPECT_NEAR(got, expected, tolerance * std::max(std::abs(expected), 1e-12)) << what;
}

// Shared rays are an exact rewrite of the duplicated batch: the same loss, the same ray
// colours and depths, the same field and pose gradients (up to float rounding in sums).
TEST_F(GpuTest, SharedRaysGiveTheLossAndGradientsOfTheDuplicatedBatch) {
  SharedRig rig(ctx());
  struct Case {
    uint32_t level, patches_slot0, patches_slot1;
  };
  for (Case c : {Case{0, 900, 700}, Case{1, 40, 30}, Case{2, 6, 4}}) {
    SCOPED_TRACE("level " + std::to_string(c.level));
    std::mt19937 rng(20 + c.level);
    // Lone rays are drawn stratified, so they repeat only once the draws outnumber the pixels:
    // at level 0 a border leaves 24 x 16 of them.
    const uint32_t border = c.level == 0 ? 12 : 0;
    loss::PatchBatch shared = loss::sample_patches({&rig.pyramid, &rig.pyramid}, c.level,
                                                   {c.patches_slot0, c.patches_slot1}, rng, loss::RaySharing::Shared, border);
    loss::PatchBatch duplicated = loss::expand_shared_rays(shared);
    ASSERT_GT(shared.shared_fraction(), 0.1);
    ASSERT_LE(shared.patch_ray_count(), 2048u);

    IterationOutput a = rig.run(shared);
    ASSERT_TRUE(rig.renderer.shares_rays());
    ASSERT_EQ(rig.renderer.ray_count(), shared.ray_count());
    ASSERT_EQ(rig.renderer.patch_ray_count(), shared.patch_ray_count());
    IterationOutput again = rig.run(shared);
    IterationOutput b = rig.run(duplicated);
    ASSERT_FALSE(rig.renderer.shares_rays());

    // The renderer's part is deterministic: no atomics in the shared gathers.
    EXPECT_EQ(a.grad_density, again.grad_density);
    EXPECT_EQ(a.loss.total(), again.loss.total());

    EXPECT_GT(b.loss.rgb, 0);
    EXPECT_GT(b.loss.depth, 0);
    EXPECT_GT(b.loss.kl, 0);
    expect_relative(a.loss.rgb, b.loss.rgb, 1e-5, "rgb loss");
    expect_relative(a.loss.depth, b.loss.depth, 1e-5, "depth loss");
    expect_relative(a.loss.kl, b.loss.kl, 1e-5, "kl loss");

    for (uint32_t position = 0; position < shared.patch_ray_count(); ++position) {
      const uint32_t ray = shared.ray_of(position);
      for (int k = 0; k < 4; ++k) ASSERT_NEAR(a.colour[4 * ray + k], b.colour[4 * position + k], 1e-6) << position;
      ASSERT_NEAR(a.cells[4 * ray], b.cells[4 * position], 1e-6) << position;     // depth
      ASSERT_EQ(a.cells[4 * ray + 2], b.cells[4 * position + 2]) << position;    // valid
      ASSERT_EQ(a.cells[4 * ray + 3], b.cells[4 * position + 3]) << position;    // used samples
      ASSERT_EQ(a.offsets[ray + 1] - a.offsets[ray], b.offsets[position + 1] - b.offsets[position]) << position;
    }
    // Each shared sample sits where its copies do, and its density and colour gradients are the
    // sums over the positions that use its ray.
    std::vector<std::vector<uint32_t>> positions(shared.ray_count());
    for (uint32_t position = 0; position < shared.patch_ray_count(); ++position)
      positions[shared.ray_of(position)].push_back(position);
    const double density_scale = max_abs(a.grad_density), rgb_scale = max_abs(a.grad_rgb);
    ASSERT_GT(density_scale, 0);
    ASSERT_GT(rgb_scale, 0);
    for (uint32_t ray = 0; ray < shared.ray_count(); ++ray)
      for (uint32_t k = 0; k < a.offsets[ray + 1] - a.offsets[ray]; ++k) {
        double sum = 0;
        Eigen::Vector3d rgb_sum = Eigen::Vector3d::Zero();
        for (uint32_t position : positions[ray]) {
          const uint32_t j = b.offsets[position] + k;
          sum += b.grad_density[j];
          rgb_sum += Eigen::Vector3d(b.grad_rgb[4 * j], b.grad_rgb[4 * j + 1], b.grad_rgb[4 * j + 2]);
          for (int c = 0; c < 4; ++c) ASSERT_EQ(a.samples[4 * (a.offsets[ray] + k) + c], b.samples[4 * j + c]) << ray << " " << k;
        }
        const uint32_t i = a.offsets[ray] + k;
        ASSERT_NEAR(a.grad_density[i], sum, 1e-5 * density_scale) << ray << " " << k;
        for (int c = 0; c < 3; ++c) ASSERT_NEAR(a.grad_rgb[4 * i + c], rgb_sum[c], 1e-5 * rgb_scale) << ray << " " << k;
      }

    for (field::ParameterGroup g : field::kFieldGroups) {
      const std::string_view group = g.name();
      const auto& got = a.field_gradients[group];
      const auto& expected = b.field_gradients[group];
      ASSERT_EQ(got.size(), expected.size());
      const double scale = max_abs(expected);
      ASSERT_GT(scale, 0) << group;
      for (size_t i = 0; i < got.size(); ++i) ASSERT_NEAR(got[i], expected[i], 1e-5 * scale) << group << " " << i;
    }
    // The field's hash-grid position gradient sums large terms of both signs over levels and
    // corners (their partial sums are ~1e5 times the result here), so float rounding in its
    // upstream gradients, which sharing reorders, moves single samples' position gradients by
    // up to tens of percent; the slot sums agree to about 2.5e-4 of their largest component.
    // The pose reduction itself is checked at 1e-5 in PoseGradientsOfSharedRaysSumTheirCopies.
    for (uint32_t slot = 0; slot < 2; ++slot) {
      std::vector<float> expected(b.pose_gradients.begin() + 6 * slot, b.pose_gradients.begin() + 6 * slot + 6);
      const double scale = max_abs(expected);
      ASSERT_GT(scale, 0) << "slot " << slot;
      for (int i = 0; i < 6; ++i)
        EXPECT_NEAR(a.pose_gradients[6 * slot + i], expected[i], 1e-3 * scale) << "slot " << slot << " component " << i;
    }
  }
}

// Mapping's batch: drawn on the device from each frame's pyramid, one draw after the other, it is
// the host reference's draws laid end to end, with the same loss and the same field and
// per-slot pose gradients (the device pyramids' colours differ from the host's by float
// rounding). A slot without patches gets an empty range. Tiles of loss pixels (their rays
// shared by the layout) give what the host's shared batch gives through its index.
TEST_F(GpuTest, ADeviceBatchOverTwoFramesIsTheirHostDrawsLaidEndToEnd) {
  SharedRig rig(ctx());
  Frame other = rig.frame;
  std::mt19937 rng(5);
  for (auto& c : other.rgb) c = rng() % 256;
  const std::vector<loss::ImageLevel> other_pyramid = loss::build_pyramid(other, 2);
  const std::unique_ptr<loss::DevicePyramid> first = loss::DevicePyramid::built(ctx(), rig.frame, 2);
  const std::unique_ptr<loss::DevicePyramid> second = loss::DevicePyramid::built(ctx(), other, 2);
  struct Case {
    uint32_t level, patches_slot0, patches_slot1, tile = 1;
  };
  for (Case c : {Case{0, 700, 500}, Case{1, 30, 20}, Case{2, 5, 3}, Case{1, 0, 40}, Case{1, 18, 27, 3},
                 Case{2, 8, 4, 2}}) {
    SCOPED_TRACE("level " + std::to_string(c.level) + ", " + std::to_string(c.patches_slot0) + " + " +
                 std::to_string(c.patches_slot1) + " patches in tiles of " + std::to_string(c.tile));
    const loss::PatchDraw draw0{c.level, c.patches_slot0, 0, 9, 40 + c.level, 0, c.tile};
    const loss::PatchDraw draw1{c.level, c.patches_slot1, 0, 9, 50 + c.level, 1, c.tile};
    const Renderer::SlotDraw draws[] = {{first.get(), draw0}, {second.get(), draw1}};
    IterationOutput device = rig.run_with([&] { rig.renderer.set_device_batch(rig.recorder, draws, rig.intrinsics); });
    EXPECT_EQ(rig.renderer.shares_rays(), c.tile > 1);

    loss::PatchBatch host =
        loss::sample_patches_on_counter(rig.pyramid, c.level, draw0.patches, 0, draw0.seed, draw0.phase, 0, c.tile);
    const loss::PatchBatch b =
        loss::sample_patches_on_counter(other_pyramid, c.level, draw1.patches, 0, draw1.seed, draw1.phase, 1, c.tile);
    const uint32_t rays0 = host.ray_count();
    for (uint32_t ray : b.patch_rays) host.patch_rays.push_back(rays0 + ray);
    host.ray_multiplicity.insert(host.ray_multiplicity.end(), b.ray_multiplicity.begin(), b.ray_multiplicity.end());
    host.requests.insert(host.requests.end(), b.requests.begin(), b.requests.end());
    host.targets.insert(host.targets.end(), b.targets.begin(), b.targets.end());
    host.slot_ranges = {{0u, rays0}, {rays0, host.ray_count()}};
    host.valid_depth_patches += b.valid_depth_patches;
    host.valid_depth_rays += b.valid_depth_rays;
    IterationOutput expected = rig.run(host);

    ASSERT_EQ(rig.renderer.ray_count(), host.ray_count());
    ASSERT_EQ(device.offsets, expected.offsets) << "the same rays march the same samples";
    EXPECT_EQ(device.samples, expected.samples);
    EXPECT_GT(expected.loss.rgb, 0);
    EXPECT_GT(expected.loss.kl, 0);
    expect_relative(device.loss.rgb, expected.loss.rgb, 1e-5, "rgb loss");
    expect_relative(device.loss.depth, expected.loss.depth, 1e-5, "depth loss");
    expect_relative(device.loss.kl, expected.loss.kl, 1e-5, "kl loss");
    for (field::ParameterGroup g : field::kFieldGroups) {
      const auto& got = device.field_gradients[g.name()];
      const auto& want = expected.field_gradients[g.name()];
      ASSERT_EQ(got.size(), want.size());
      const double scale = max_abs(want);
      ASSERT_GT(scale, 0) << g.name();
      for (size_t i = 0; i < got.size(); ++i) ASSERT_NEAR(got[i], want[i], 1e-4 * scale) << g.name() << " " << i;
    }
    for (uint32_t slot = 0; slot < 2; ++slot) {
      const bool drawn = (slot == 0 ? c.patches_slot0 : c.patches_slot1) > 0;
      const std::vector<float> want(expected.pose_gradients.begin() + 6 * slot, expected.pose_gradients.begin() + 6 * slot + 6);
      const double scale = max_abs(want);
      if (!drawn) {
        EXPECT_EQ(max_abs(std::vector<float>(device.pose_gradients.begin() + 6 * slot,
                                             device.pose_gradients.begin() + 6 * slot + 6)),
                  0.0)
            << "slot " << slot << " has no rays";
        continue;
      }
      ASSERT_GT(scale, 0) << "slot " << slot;
      for (int i = 0; i < 6; ++i)
        EXPECT_NEAR(device.pose_gradients[6 * slot + i], want[i], 1e-4 * scale) << "slot " << slot << " component " << i;
    }
  }
  // Draws at two levels, or out of slot order, are refused.
  const Renderer::SlotDraw mixed[] = {{first.get(), {0, 4, 0, 9, 1, 0}}, {second.get(), {1, 4, 0, 9, 2, 1}}};
  const Renderer::SlotDraw unordered[] = {{second.get(), {0, 4, 0, 9, 2, 1}}, {first.get(), {0, 4, 0, 9, 1, 0}}};
  rig.recorder.begin();
  EXPECT_THROW(rig.renderer.set_device_batch(rig.recorder, mixed, rig.intrinsics), std::invalid_argument);
  EXPECT_THROW(rig.renderer.set_device_batch(rig.recorder, unordered, rig.intrinsics), std::invalid_argument);
  rig.recorder.submit_and_wait();
}

// The pose reduction over slot ranges of shared rays: with each shared sample's position
// gradient the sum of its copies' (random) ones, the six gradients per slot are those of the
// duplicated batch.
TEST_F(GpuTest, PoseGradientsOfSharedRaysSumTheirCopies) {
  SharedRig rig(ctx());
  std::mt19937 rng(31);
  loss::PatchBatch shared = loss::sample_patches({&rig.pyramid, &rig.pyramid}, 1, {40, 30}, rng);
  loss::PatchBatch duplicated = loss::expand_shared_rays(shared);
  ASSERT_GT(shared.shared_fraction(), 0.1);
  auto pose_gradients = [&](const loss::PatchBatch& batch, const std::vector<float>& position_gradients) {
    gpu::Buffer out(ctx(), 12 * sizeof(float), "pose gradients");
    out.upload(std::vector<float>(12, 0.0f));
    rig.recorder.begin();
    rig.renderer.set_batch(rig.recorder, batch, rig.intrinsics);
    rig.renderer.record_rays_and_samples(rig.recorder, rig.store.parameters(kPoses), rig.occupancy);
    rig.recorder.submit_and_wait();
    rig.renderer.position_gradient_buffer().upload(position_gradients);
    rig.recorder.begin();
    rig.renderer.record_pose_gradients(rig.recorder, out);
    rig.recorder.submit_and_wait();
    return out.download<float>();
  };
  rig.recorder.begin();
  rig.renderer.set_batch(rig.recorder, duplicated, rig.intrinsics);
  rig.renderer.record_rays_and_samples(rig.recorder, rig.store.parameters(kPoses), rig.occupancy);
  rig.recorder.submit_and_wait();
  const uint32_t positions = duplicated.ray_count();
  const auto copy_offsets = rig.renderer.offsets_buffer().download<uint32_t>(0, positions + 1);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  std::vector<float> copy_gradients(static_cast<size_t>(copy_offsets[positions]) * 4);
  for (float& g : copy_gradients) g = uniform(rng);
  const std::vector<float> expected = pose_gradients(duplicated, copy_gradients);

  rig.recorder.begin();
  rig.renderer.set_batch(rig.recorder, shared, rig.intrinsics);
  rig.renderer.record_rays_and_samples(rig.recorder, rig.store.parameters(kPoses), rig.occupancy);
  rig.recorder.submit_and_wait();
  const uint32_t rays = shared.ray_count();
  const auto offsets = rig.renderer.offsets_buffer().download<uint32_t>(0, rays + 1);
  std::vector<double> sums(static_cast<size_t>(offsets[rays]) * 4, 0.0);
  for (uint32_t position = 0; position < positions; ++position) {
    const uint32_t ray = shared.ray_of(position);
    ASSERT_EQ(offsets[ray + 1] - offsets[ray], copy_offsets[position + 1] - copy_offsets[position]);
    for (uint32_t k = 0; k < offsets[ray + 1] - offsets[ray]; ++k)
      for (int c = 0; c < 4; ++c) sums[4 * (offsets[ray] + k) + c] += copy_gradients[4 * (copy_offsets[position] + k) + c];
  }
  const std::vector<float> got = pose_gradients(shared, std::vector<float>(sums.begin(), sums.end()));
  for (uint32_t slot = 0; slot < 2; ++slot) {
    const double scale = max_abs(std::vector<float>(expected.begin() + 6 * slot, expected.begin() + 6 * slot + 6));
    ASSERT_GT(scale, 0.1) << "slot " << slot;
    for (int i = 0; i < 6; ++i)
      EXPECT_NEAR(got[6 * slot + i], expected[6 * slot + i], 1e-5 * scale) << "slot " << slot << " component " << i;
  }
}

// The double reference on the shared layout equals the reference on the duplicated layout:
// the same losses, and each shared sample's gradient is the sum over its copies.
TEST(ReferenceLoss, SharedLayoutEqualsTheDuplicatedLayout) {
  Frame frame;
  frame.intrinsics = Intrinsics{20, 16, 20.0, 20.0, 9.5, 7.5};
  std::mt19937 rng(3);
  frame.rgb.resize(20 * 16 * 3);
  for (auto& c : frame.rgb) c = rng() % 256;
  frame.depth.resize(20 * 16);
  for (auto& d : frame.depth) d = rng() % 5 == 0 ? 0.0f : 0.95f + (rng() % 100) * 1e-3f;
  auto pyramid = loss::build_pyramid(frame, 1);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (uint32_t level : {0u, 1u}) {
    // Lone rays are drawn stratified: 500 of them on 320 pixels repeat some.
    loss::PatchBatch shared = loss::sample_patches({&pyramid, &pyramid}, level, {level == 0 ? 500u : 12u, 8u}, rng);
    loss::PatchBatch duplicated = loss::expand_shared_rays(shared);
    ASSERT_GT(shared.shared_fraction(), 0.2);
    std::vector<reference::Ray> rays(shared.ray_count());
    for (uint32_t r = 0; r < shared.ray_count(); ++r) {
      rays[r].measured_depth = shared.requests[4 * r + 3];
      for (int k = 0; k < 30; ++k) {
        rays[r].z.push_back(0.9 + 0.007 * k);
        rays[r].density.push_back(40 * u01(rng) + (k > 12 ? 200.0 : 0.0));
        rays[r].rgb.emplace_back(u01(rng), u01(rng), u01(rng));
      }
    }
    std::vector<reference::Ray> copies;
    for (uint32_t position = 0; position < shared.patch_ray_count(); ++position) copies.push_back(rays[shared.ray_of(position)]);
    RenderOptions render;
    render.step = 0.01f;
    loss::LossOptions options;
    options.sharpness = 2000;
    auto a = reference::evaluate(rays, shared, render, options);
    auto b = reference::evaluate(copies, duplicated, render, options);
    ASSERT_GT(b.loss.depth, 0);
    ASSERT_GT(b.loss.kl, 0);
    EXPECT_NEAR(a.loss.rgb, b.loss.rgb, 1e-12 * b.loss.rgb);
    EXPECT_NEAR(a.loss.depth, b.loss.depth, 1e-12 * b.loss.depth);
    EXPECT_NEAR(a.loss.kl, b.loss.kl, 1e-12 * b.loss.kl);
    std::vector<std::vector<double>> density_sum(rays.size());
    std::vector<std::vector<Eigen::Vector3d>> rgb_sum(rays.size());
    for (uint32_t r = 0; r < rays.size(); ++r) {
      density_sum[r].assign(rays[r].z.size(), 0.0);
      rgb_sum[r].assign(rays[r].z.size(), Eigen::Vector3d::Zero());
    }
    for (uint32_t position = 0; position < shared.patch_ray_count(); ++position)
      for (size_t k = 0; k < rays[0].z.size(); ++k) {
        density_sum[shared.ray_of(position)][k] += b.grad_density[position][k];
        rgb_sum[shared.ray_of(position)][k] += b.grad_rgb[position][k];
      }
    for (uint32_t r = 0; r < rays.size(); ++r)
      for (size_t k = 0; k < rays[r].z.size(); ++k) {
        ASSERT_NEAR(a.grad_density[r][k], density_sum[r][k], 1e-9 * (1 + std::abs(density_sum[r][k]))) << r << " " << k;
        ASSERT_NEAR((a.grad_rgb[r][k] - rgb_sum[r][k]).norm(), 0.0, 1e-12) << r << " " << k;
      }
  }
}

}  // namespace
}  // namespace slaim::render
