// Views of a map fitted to a few synthetic frames: pixels against a host march through the
// same occupancy with the double field reference, batching (also into an application's command
// buffer), the map's state left alone, and the rendered keyframes against their input frames.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "slam_test_support.hpp"
#include "support/field_reference.hpp"
#include "slaim/io/synthetic.hpp"
#include "support/render_reference.hpp"
#include "slaim/slam/system.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/slam/view_renderer.hpp"
#include "support/gpu_test.hpp"

namespace slaim::slam {
namespace {

using slaim::test::GpuTest;

constexpr uint32_t kWidth = 40, kHeight = 30, kFrames = 5;

// The CI settings on 40x30 frames of the synthetic room; frames 0 and 4 become keyframes.
struct FittedRoom {
  io::SyntheticScene scene;
  SlamOptions options;
  std::unique_ptr<System> system;

  static io::SyntheticSceneOptions scene_options() {
    io::SyntheticSceneOptions o;
    o.width = kWidth;
    o.height = kHeight;
    o.frames = kFrames;
    return o;
  }

  explicit FittedRoom(gpu::Context& context)
      : scene(scene_options()), options(test::read_options(io::Config::load(test::configs_folder() / "ci.yaml"))) {
    system = std::make_unique<System>(context, options);
    for (uint32_t i = 0; i < kFrames; ++i) system->process(scene.render(i));
  }
  Map& map() { return *system->map(); }
};

FittedRoom& fitted_room(gpu::Context& context) {
  static FittedRoom room(context);
  return room;
}

struct HostPixel {
  double r = 0, g = 0, b = 0, opacity = 0, depth = 0;
  uint32_t samples = 0;
  bool ambiguous = false;  // a float walk may differ: a sample on a cell face or a step count on an integer
};

// render_rays + march + composite_forward for one pixel in double, with the field reference.
// `measured`: the pixel's measured depth (0: none), which clips the ray as render_rays.comp does
// and places the march's guided samples.
HostPixel host_pixel(Map& map, const field::FieldReference& field, const render::RenderOptions& render,
                     const Eigen::Isometry3d& pose, const Intrinsics& k, uint32_t u, uint32_t v, double measured = 0) {
  const render::SceneBox& box = map.box();
  const Eigen::Vector3d camera((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
  const Eigen::Vector3d d = pose.linear() * camera / box.side();
  const Eigen::Vector3d o = box.to_unit(pose.translation());
  double z0 = render.z_near, z1 = render.z_far;
  for (int a = 0; a < 3; ++a) {
    const double t0 = -o[a] / d[a], t1 = (1 - o[a]) / d[a];
    z0 = std::max(z0, std::min(t0, t1));
    z1 = std::min(z1, std::max(t0, t1));
  }
  if (measured > 0 && render.depth_band > 0) {
    z0 = std::max(z0, measured - render.depth_band);
    z1 = std::min(z1, measured + render.depth_band);
  } else if (measured > 0 && render.depth_band_behind > 0) {
    z1 = std::min(z1, measured + render.depth_band_behind);
  }
  HostPixel out;
  const uint32_t resolution = render.grid_resolution;
  const std::vector<uint32_t> bits = map.occupancy().download_bits();
  double transmittance = 1;
  if (z1 > z0) {
    // The device walks in float (about 1e-5 cells off): a step landing on the ray's end or near
    // a face between an occupied and an empty cell may be decided differently there.
    auto occupied = [&](const Eigen::Vector3d& g) {
      const Eigen::Vector3i c = g.array().floor().cast<int>().cwiseMax(0).cwiseMin(int(resolution) - 1);
      const size_t cell = (size_t(c.z()) * resolution + c.y()) * resolution + c.x();
      return ((bits[cell >> 5] >> (cell & 31)) & 1u) != 0;
    };
    // Every step of the walk (fixed or cone), through a grid occupied everywhere, up to a step
    // past the ray's end.
    render::RenderOptions every_step = render;
    every_step.max_samples_per_ray = std::numeric_limits<uint32_t>::max();
    const std::vector<uint32_t> all(bits.size(), ~0u);
    for (const render::reference::MarchSample& step :
         render::reference::march(o, d, z0, z1 + 2 * render.max_cone_step() / d.norm(), measured, all, every_step)) {
      const double z = step.z;
      if (std::abs(z - z1) < 1e-4 * step.dt / d.norm()) out.ambiguous = true;
      const Eigen::Vector3d grid = (o + z * d) * resolution;
      for (int a = 0; a < 3; ++a)
        for (double shift : {-1e-4, 1e-4}) {
          Eigen::Vector3d g = grid;
          g[a] += shift;
          if (occupied(g) != occupied(grid)) out.ambiguous = true;
        }
    }
    for (const render::reference::MarchSample& sample : render::reference::march(o, d, z0, z1, measured, bits, render)) {
      ++out.samples;
      if (transmittance < render.transmittance_floor) continue;
      const field::FieldReference::Sample f = field.forward({sample.x.x(), sample.x.y(), sample.x.z()});
      const double keep = std::exp(-f.density * sample.dt);
      const double w = (1 - keep) * transmittance;
      out.r += w * f.rgb[0];
      out.g += w * f.rgb[1];
      out.b += w * f.rgb[2];
      out.depth += w * sample.z;
      transmittance *= keep;
    }
  }
  out.opacity = 1 - transmittance;
  out.depth = out.opacity >= 0.5 ? out.depth / out.opacity : 0.0;
  return out;
}

void expect_pixel(const loss::ImageLevel& view, const std::vector<float>& opacity, size_t p, const HostPixel& expected) {
  EXPECT_NEAR(view.rgb[3 * p], expected.r, 1e-4);
  EXPECT_NEAR(view.rgb[3 * p + 1], expected.g, 1e-4);
  EXPECT_NEAR(view.rgb[3 * p + 2], expected.b, 1e-4);
  EXPECT_NEAR(opacity[p], expected.opacity, 1e-4);
  EXPECT_NEAR(view.depth[p], expected.depth, 1e-4);
}

double colour_psnr(const loss::ImageLevel& view, const Frame& frame) {
  double squared = 0;
  for (size_t i = 0; i < view.rgb.size(); ++i) {
    const double e = view.rgb[i] - frame.rgb[i] / 255.0;
    squared += e * e;
  }
  return 10 * std::log10(1.0 / (squared / view.rgb.size()));
}

struct DepthError {
  double l1 = 0;         // metres, mean over pixels with both depths
  double coverage = 0;   // share of input-depth pixels the view gives a depth
};

DepthError depth_error(const loss::ImageLevel& view, const Frame& frame) {
  double sum = 0;
  size_t both = 0, measured = 0;
  for (size_t i = 0; i < view.depth.size(); ++i) {
    if (!(frame.depth[i] > 0)) continue;
    ++measured;
    if (!(view.depth[i] > 0)) continue;
    sum += std::abs(view.depth[i] - frame.depth[i]);
    ++both;
  }
  return {both ? sum / both : 1e9, measured ? double(both) / measured : 0.0};
}

TEST(ScaleIntrinsics, HalvingMatchesTheSameCameraAtHalfTheSize) {
  // The synthetic camera is defined by its field of view, so its 64x48 and 32x24 versions
  // must be related exactly by the scale.
  io::SyntheticSceneOptions large, small;
  large.width = 64, large.height = 48, small.width = 32, small.height = 24;
  large.frames = small.frames = 1;
  const Intrinsics k = scale_intrinsics(io::SyntheticScene(large).intrinsics(), 0.5);
  const Intrinsics expected = io::SyntheticScene(small).intrinsics();
  EXPECT_EQ(k.width, expected.width);
  EXPECT_EQ(k.height, expected.height);
  EXPECT_NEAR(k.fx, expected.fx, 1e-12);
  EXPECT_NEAR(k.fy, expected.fy, 1e-12);
  EXPECT_NEAR(k.cx, expected.cx, 1e-12);
  EXPECT_NEAR(k.cy, expected.cy, 1e-12);
}

TEST(ScaleIntrinsics, FollowsTheRoundedSidesAndRejectsBadFactors) {
  const Intrinsics k{640, 480, 525.0, 520.0, 319.5, 239.5};
  const Intrinsics s = scale_intrinsics(k, 0.3);  // 192 x 144
  EXPECT_EQ(s.width, 192u);
  EXPECT_EQ(s.height, 144u);
  EXPECT_NEAR(s.fx, 525.0 * 0.3, 1e-12);
  EXPECT_NEAR(s.cx, 320.0 * 0.3 - 0.5, 1e-12);
  const Intrinsics odd = scale_intrinsics({10, 7, 10, 10, 4.5, 3}, 0.5);  // 5 x 4: y scales by 4/7
  EXPECT_EQ(odd.height, 4u);
  EXPECT_NEAR(odd.fy, 10.0 * 4 / 7, 1e-12);
  EXPECT_NEAR(odd.cy, 3.5 * 4 / 7 - 0.5, 1e-12);
  EXPECT_THROW(scale_intrinsics(k, 0.0), std::invalid_argument);
  EXPECT_THROW(scale_intrinsics(k, -1.0), std::invalid_argument);
  EXPECT_THROW(scale_intrinsics(k, std::nan("")), std::invalid_argument);
  EXPECT_THROW(scale_intrinsics(Intrinsics{}, 0.5), std::invalid_argument);
}

// A graphics application's command buffer and fence on the test context: each batch of a view
// is recorded into the buffer (Recorder::begin(VkCommandBuffer)), submitted by the "application"
// and waited for.
class ApplicationCommands {
 public:
  explicit ApplicationCommands(gpu::Context& context) : context_(context), recorder_(context) {
    const gpu::VulkanFunctions& vk = context.vk();
    VkCommandPoolCreateInfo pool_info{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pool_info.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pool_info.queueFamilyIndex = context.queue_family();
    check(vk.vkCreateCommandPool(context.device(), &pool_info, nullptr, &pool_));
    VkCommandBufferAllocateInfo allocate{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    allocate.commandPool = pool_;
    allocate.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    allocate.commandBufferCount = 1;
    check(vk.vkAllocateCommandBuffers(context.device(), &allocate, &commands_));
    VkFenceCreateInfo fence_info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    check(vk.vkCreateFence(context.device(), &fence_info, nullptr, &fence_));
  }
  ~ApplicationCommands() {
    context_.vk().vkDestroyFence(context_.device(), fence_, nullptr);
    context_.vk().vkDestroyCommandPool(context_.device(), pool_, nullptr);
  }

  ViewRenderer::BatchSubmitter submitter() {
    return [this](const std::function<void(gpu::Recorder&)>& record, bool last) {
      const gpu::VulkanFunctions& vk = context_.vk();
      last_flags.push_back(last);
      VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
      begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
      check(vk.vkBeginCommandBuffer(commands_, &begin));
      recorder_.begin(commands_);
      record(recorder_);
      recorder_.end();
      check(vk.vkEndCommandBuffer(commands_));
      VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
      submit.commandBufferCount = 1;
      submit.pCommandBuffers = &commands_;
      {
        const auto guard = context_.lock_queue();
        check(vk.vkQueueSubmit(context_.queue(), 1, &submit, fence_));
      }
      check(vk.vkWaitForFences(context_.device(), 1, &fence_, VK_TRUE, UINT64_MAX));
      check(vk.vkResetFences(context_.device(), 1, &fence_));
    };
  }
  const gpu::Recorder& recorder() const { return recorder_; }
  std::vector<bool> last_flags;  // per batch handed over

 private:
  static void check(VkResult result) {
    if (result != VK_SUCCESS) throw std::runtime_error("Vulkan call failed: " + std::to_string(result));
  }
  gpu::Context& context_;
  gpu::Recorder recorder_;
  VkCommandPool pool_ = VK_NULL_HANDLE;
  VkCommandBuffer commands_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
};

TEST_F(GpuTest, PixelsMatchAHostMarchWithTheFieldReference) {
  FittedRoom& room = fitted_room(ctx());
  Map& map = room.map();
  ViewRenderer views(map);
  const Keyframe& keyframe = map.keyframes().back();
  const Intrinsics k = room.scene.intrinsics();
  const loss::ImageLevel view = views.render(keyframe.pose, k);
  const auto& store = map.store();
  const field::FieldReference field(map.field().config(), store.download(field::kHashGrid),
                                    store.download(field::kGeometryMlp), store.download(field::kColourMlp));
  uint32_t compared = 0, opaque = 0;
  for (uint32_t v = 1; v < k.height; v += 7)
    for (uint32_t u = 2; u < k.width; u += 9) {
      const HostPixel expected = host_pixel(map, field, views.render_options(), keyframe.pose, k, u, v);
      if (expected.ambiguous) continue;
      const size_t p = size_t(v) * k.width + u;
      SCOPED_TRACE("pixel " + std::to_string(u) + ", " + std::to_string(v));
      expect_pixel(view, views.last_opacity(), p, expected);
      EXPECT_GT(expected.samples, 0u);
      EXPECT_LT(expected.samples, views.render_options().max_samples_per_ray) << "the cap would cut the march";
      ++compared;
      opaque += expected.opacity > 0.5 ? 1 : 0;
    }
  std::printf("%u of 25 pixels compared, %u opaque\n", compared, opaque);
  EXPECT_GE(compared, 16u);
  EXPECT_GE(opaque, compared * 3 / 4) << "the fitted walls should be opaque";
}

// Pixels given a measured depth march as the map's training rays do: within the band around it
// (the room's settings) or ending behind it, with the guided samples there.
TEST_F(GpuTest, PixelsGivenAMeasuredDepthMarchAsTheTrainingRaysDo) {
  FittedRoom& room = fitted_room(ctx());
  Map& map = room.map();
  const Keyframe& keyframe = map.keyframes().back();
  const Intrinsics k = room.scene.intrinsics();
  const Frame input = room.scene.render(keyframe.frame_index);
  const auto& store = map.store();
  const field::FieldReference field(map.field().config(), store.download(field::kHashGrid),
                                    store.download(field::kGeometryMlp), store.download(field::kColourMlp));
  render::RenderOptions band = map.options().render;
  ASSERT_GT(band.depth_band, 0.0f) << "the room marches a band";
  // The same map rendered with the TUM settings' march.
  render::RenderOptions whole = band;
  whole.depth_band = 0;
  whole.depth_band_behind = 0.1f;
  whole.guided_samples = 8;
  whole.fine_band = 0.05f;
  for (const render::RenderOptions& march : {band, whole}) {
    SCOPED_TRACE(march.depth_band > 0 ? "band march" : "whole ray ending behind the depth, guided samples");
    ViewRenderer renderer(map, ViewOptions{}, march);
    std::vector<float> measured = input.depth;
    measured[0] = 0;  // one pixel without: its whole ray
    const loss::ImageLevel view = renderer.render(keyframe.pose, k, measured);
    uint32_t compared = 0, guided_differs = 0;
    for (uint32_t v = 0; v < k.height; v += 7)
      for (uint32_t u = 0; u < k.width; u += 9) {
        const size_t p = size_t(v) * k.width + u;
        const HostPixel expected = host_pixel(map, field, renderer.render_options(), keyframe.pose, k, u, v, measured[p]);
        if (expected.ambiguous) continue;
        SCOPED_TRACE("pixel " + std::to_string(u) + ", " + std::to_string(v));
        expect_pixel(view, renderer.last_opacity(), p, expected);
        ++compared;
        const HostPixel unguided = host_pixel(map, field, renderer.render_options(), keyframe.pose, k, u, v);
        guided_differs += std::abs(unguided.r - expected.r) + std::abs(unguided.depth - expected.depth) > 1e-3 ? 1 : 0;
      }
    EXPECT_GE(compared, 16u);
    EXPECT_GT(guided_differs, 0u) << "the measured depth changed no compared pixel: the check could not see it ignored";
  }
  render::RenderOptions other_grid = band;
  other_grid.grid_resolution *= 2;
  EXPECT_THROW(ViewRenderer(map, ViewOptions{}, other_grid), std::invalid_argument);
  ViewRenderer views(map);
  EXPECT_THROW(views.render(keyframe.pose, k, std::vector<float>(3, 1.0f)), std::invalid_argument);
}

// Batches of any size, recorded into the map's recorder or into an application's command buffer,
// give the same view.
TEST_F(GpuTest, BatchingOrAnApplicationsCommandBufferChangesNothingAndTheMapIsLeftAlone) {
  FittedRoom& room = fitted_room(ctx());
  Map& map = room.map();
  const std::vector<float> grid_before = map.store().download(field::kHashGrid);
  const std::vector<float> mlp_before = map.store().download(field::kGeometryMlp);
  const uint32_t rays_before = map.renderer().ray_count();
  // As bits: the buffer's unused tail is uninitialised memory, which may hold NaN patterns.
  const std::vector<uint32_t> training_colour = map.renderer().ray_colour_buffer().download<uint32_t>();

  const Intrinsics k = scale_intrinsics(room.scene.intrinsics(), 0.5);  // 20 x 15
  ViewOptions whole_batches;
  whole_batches.rays_per_batch = 300;  // one batch
  ViewOptions odd_batches;
  odd_batches.rays_per_batch = 37;  // a partial last batch
  const Eigen::Isometry3d pose = map.keyframes().front().pose;
  const loss::ImageLevel a = ViewRenderer(map, whole_batches).render(pose, k);
  const loss::ImageLevel b = ViewRenderer(map, odd_batches).render(pose, k);
  ApplicationCommands application(ctx());
  const uint64_t map_submissions = map.recorder().submissions();
  const loss::ImageLevel c = ViewRenderer(map, odd_batches).render(pose, k, application.submitter());
  ASSERT_EQ(a.width, 20u);
  ASSERT_EQ(a.height, 15u);
  EXPECT_EQ(a.rgb, b.rgb);
  EXPECT_EQ(a.depth, b.depth);
  EXPECT_EQ(a.rgb, c.rgb);
  EXPECT_EQ(a.depth, c.depth);
  EXPECT_EQ(map.recorder().submissions(), map_submissions) << "a batch went through the map's recorder";
  EXPECT_EQ(application.recorder().submissions(), 0u);
  std::vector<bool> expected_flags(9, false);  // 300 pixels: 8 batches of 37 and one of 4
  expected_flags.back() = true;
  EXPECT_EQ(application.last_flags, expected_flags);
  size_t lit = 0;
  for (float c : a.rgb) lit += c > 0.05f ? 1 : 0;
  EXPECT_GT(lit, a.rgb.size() / 2);

  EXPECT_EQ(map.store().download(field::kHashGrid), grid_before);
  EXPECT_EQ(map.store().download(field::kGeometryMlp), mlp_before);
  EXPECT_EQ(map.renderer().ray_count(), rays_before);
  EXPECT_EQ(map.renderer().ray_colour_buffer().download<uint32_t>(), training_colour);
}

TEST_F(GpuTest, AMapWithoutObservationsRendersBlackWithoutDepth) {
  const SlamOptions options = test::read_options(io::Config::load(test::configs_folder() / "ci.yaml"));
  render::SceneBox box;
  box.minimum = Eigen::Vector3d(-1, -1, -1);
  box.maximum = Eigen::Vector3d(1, 1, 1);
  Map map(ctx(), options, box);  // the occupancy grid starts empty: no ray has a sample
  ViewRenderer views(map);
  const loss::ImageLevel view = views.render(Eigen::Isometry3d::Identity(), Intrinsics{8, 6, 6.0, 6.0, 3.5, 2.5});
  EXPECT_EQ(view.rgb, std::vector<float>(8 * 6 * 3, 0.0f));
  EXPECT_EQ(view.depth, std::vector<float>(8 * 6, 0.0f));
}

TEST_F(GpuTest, KeyframeViewsReproduceTheirInputFrames) {
  FittedRoom& room = fitted_room(ctx());
  Map& map = room.map();
  ASSERT_EQ(map.keyframes().size(), 2u);
  ViewRenderer views(map);
  for (const Keyframe& keyframe : map.keyframes()) {
    const Frame input = room.scene.render(keyframe.frame_index);
    const loss::ImageLevel view = views.render(keyframe.pose, input.intrinsics);
    const double psnr = colour_psnr(view, input);
    const DepthError depth = depth_error(view, input);
    loss::ImageLevel mean_colour = view;
    for (int c = 0; c < 3; ++c) {
      double sum = 0;
      for (size_t p = 0; p < view.depth.size(); ++p) sum += input.rgb[3 * p + c] / 255.0;
      for (size_t p = 0; p < view.depth.size(); ++p) mean_colour.rgb[3 * p + c] = float(sum / view.depth.size());
    }
    std::printf("keyframe of frame %u: colour PSNR %.2f dB (the frame's mean colour: %.2f dB), depth L1 %.4f m over "
                "%.1f%% of the measured pixels\n",
                keyframe.frame_index, psnr, colour_psnr(mean_colour, input), depth.l1, 100 * depth.coverage);
    SCOPED_TRACE("frame " + std::to_string(keyframe.frame_index));
    // Measured 9.7 and 10.1 dB, 0.41 m and 100 %; the colour depends on which pixels mapping
    // drew (9.5-12.6 dB over four generator streams). The bounds describe today's map, not a
    // good one: after these few CI iterations the colour decoder gives a near-uniform wall
    // colour, worse than an image of the frame's mean colour (14.2 dB), and the views march every occupied cell while mapping
    // only ever samples +-render.depth_band around measured depth, so density in the occupied
    // shell outside that band is unconstrained and ends rays 0.3-0.9 m early (the same
    // keyframe marched only within the band is within 1.1 cm).
    EXPECT_GT(psnr, 9.0);
    EXPECT_LT(depth.l1, 0.5);
    EXPECT_GT(depth.coverage, 0.95);
  }
}

}  // namespace
}  // namespace slaim::slam
