// Frames handed over on the device (System::process / track with a DeviceFrame), as an
// application's camera upload would give them: the same images reach tracking and mapping as
// from the host, bit for bit, so the trajectory is the host's up to the order in which float
// atomics add (two runs of the same frames differ at that level too).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <string>

#include "slam_test_support.hpp"
#include "slaim/eval/ate.hpp"
#include "slaim/gpu/buffer.hpp"
#include "slaim/slam/system.hpp"
#include "support/gpu_test.hpp"

namespace slaim::slam {
namespace {

using slaim::test::GpuTest;

// A frame's images in buffers laid out as a camera driver might: RGBA with padded rows after a
// header, float depth at an offset.
struct ApplicationImages {
  gpu::Buffer colour, depth;
  DeviceFrame frame;

  static constexpr uint32_t kColourHeader = 36, kDepthHeader = 8, kRowPadding = 16;

  ApplicationImages(gpu::Context& context, const Frame& host) {
    const uint32_t w = host.intrinsics.width, h = host.intrinsics.height;
    const uint32_t colour_pitch = 4 * w + kRowPadding, depth_pitch = 4 * w + kRowPadding;
    std::vector<uint8_t> rgba(kColourHeader + size_t(colour_pitch) * h, 0x5A);
    std::vector<uint8_t> depth_bytes(kDepthHeader + size_t(depth_pitch) * h, 0xFF);
    for (uint32_t y = 0; y < h; ++y)
      for (uint32_t x = 0; x < w; ++x) {
        const size_t i = size_t(y) * w + x;
        std::memcpy(&rgba[kColourHeader + y * colour_pitch + 4 * x], &host.rgb[3 * i], 3);
        std::memcpy(&depth_bytes[kDepthHeader + y * depth_pitch + 4 * x], &host.depth[i], 4);
      }
    colour = gpu::Buffer(context, rgba.size(), "application colour");
    depth = gpu::Buffer(context, depth_bytes.size(), "application depth");
    colour.upload(rgba.data(), rgba.size());
    depth.upload(depth_bytes.data(), depth_bytes.size());
    frame.index = host.index;
    frame.timestamp = host.timestamp;
    frame.intrinsics = host.intrinsics;
    frame.colour = colour.handle();
    frame.colour_offset = kColourHeader;
    frame.colour_layout = loss::ColourLayout::rgba8;
    frame.colour_row_pitch = colour_pitch;
    frame.depth = depth.handle();
    frame.depth_offset = kDepthHeader;
    frame.depth_layout = loss::DepthLayout::float32_metres;
    frame.depth_row_pitch = depth_pitch;
    frame.ground_truth = host.ground_truth;
    frame.name = "camera frame " + std::to_string(host.index);
  }
};

SlamOptions pyramid_options() {
  SlamOptions options = test::tiny_options();
  // Two pyramid levels, so that the device pyramid's coarse levels are used too.
  options.tracking.pyramid_level = 1;
  options.tracking.rays = 250;
  options.mapping.pyramid_level = 1;
  return options;
}

TEST_F(GpuTest, DeviceFramesTrackAndMapAsTheSameHostFrames) {
  const uint32_t frames = 5;
  const io::SyntheticScene scene = test::synthetic_room(64, 48, frames);
  const SlamOptions options = pyramid_options();
  System from_host(ctx(), options), from_device(ctx(), options);
  for (uint32_t i = 0; i < frames; ++i) {
    const Frame frame = scene.render(i);
    const FrameResult host = from_host.process(frame);
    ApplicationImages images(ctx(), frame);
    const FrameResult device = from_device.process(images.frame);
    EXPECT_EQ(device.valid_depth_fraction, host.valid_depth_fraction) << "frame " << i;
    EXPECT_EQ(device.keyframe, host.keyframe) << "frame " << i;
    EXPECT_NEAR(device.tracking.last.total(), host.tracking.last.total(), 1e-3 * host.tracking.last.total()) << "frame " << i;
    EXPECT_LT((device.pose.translation() - host.pose.translation()).norm(), 1e-4) << "frame " << i;
  }
  const auto host_poses = from_host.trajectory(), device_poses = from_device.trajectory();
  ASSERT_EQ(device_poses.size(), host_poses.size());
  for (size_t i = 0; i < host_poses.size(); ++i) {
    EXPECT_LT((device_poses[i].pose.translation() - host_poses[i].pose.translation()).norm(), 1e-4) << "frame " << i;
    EXPECT_LT(Eigen::AngleAxisd(device_poses[i].pose.linear().transpose() * host_poses[i].pose.linear()).angle(), 1e-4)
        << "frame " << i;
  }
  // The keyframes kept for mapping hold the images the device decoded: the host's.
  ASSERT_EQ(from_device.map()->keyframes().size(), from_host.map()->keyframes().size());
  for (size_t k = 0; k < from_host.map()->keyframes().size(); ++k) {
    ASSERT_TRUE(from_host.map()->keyframes()[k].pyramid && from_device.map()->keyframes()[k].pyramid) << "keyframe " << k;
    const std::vector<loss::ImageLevel> a = from_host.map()->keyframes()[k].pyramid->download();
    const std::vector<loss::ImageLevel> b = from_device.map()->keyframes()[k].pyramid->download();
    ASSERT_EQ(a.size(), b.size());
    for (size_t l = 0; l < a.size(); ++l) {
      EXPECT_EQ(a[l].rgb, b[l].rgb) << "keyframe " << k << " level " << l;
      EXPECT_EQ(a[l].depth, b[l].depth) << "keyframe " << k << " level " << l;
    }
  }
  const eval::AteResult ate = eval::absolute_trajectory_error(test::estimate_of(from_device), scene.trajectory());
  EXPECT_LT(ate.translation.rmse, 0.03);
}

// A tracked frame's pyramid is built in its tracking phase's submission: one submission (and
// one host wait) for both, from the host as from the device; only the first frame, which is
// not tracked, builds it alone.
TEST_F(GpuTest, ATrackedFramesPyramidIsBuiltInItsTrackingSubmission) {
  const uint32_t frames = 4;
  const io::SyntheticScene scene = test::synthetic_room(64, 48, frames);
  for (bool device : {false, true}) {
    SCOPED_TRACE(device ? "device frames" : "host frames");
    System system(ctx(), pyramid_options());
    system.set_kernel_profiling(true);
    for (uint32_t i = 0; i < frames; ++i) {
      const Frame frame = scene.render(i);
      ApplicationImages images(ctx(), frame);
      const FrameResult result = device ? system.process(images.frame) : system.process(frame);
      EXPECT_EQ(result.state, TrackingState::tracking) << "frame " << i;
      EXPECT_GT(result.valid_depth_fraction, 0.9) << "frame " << i;
    }
    std::map<std::string, gpu::Recorder::SectionProfile> sections;
    for (const auto& section : system.kernel_profiles()) sections[section.section] = section;
    ASSERT_TRUE(sections.count("frame pyramid") && sections.count("tracking"));
    EXPECT_EQ(sections["frame pyramid"].submissions, 1u);
    EXPECT_EQ(sections["tracking"].submissions, frames - 1);
    for (const char* kernel : {"frame_decode", "pyramid_reduce", "patch_sample"}) {
      const auto& kernels = sections["tracking"].kernels;
      EXPECT_TRUE(std::any_of(kernels.begin(), kernels.end(), [&](const auto& k) { return k.kernel == kernel; }))
          << "the tracking submissions ran no " << kernel;
    }
  }
}

TEST_F(GpuTest, DeviceFramesStreamThroughAsynchronousMapping) {
  SlamOptions options = pyramid_options();
  options.mapping.asynchronous = true;
  const uint32_t frames = 5;
  const io::SyntheticScene scene = test::synthetic_room(64, 48, frames);
  System system(ctx(), options);
  std::vector<ApplicationImages> inputs;
  inputs.reserve(frames);
  for (uint32_t i = 0; i < frames; ++i) {
    // Each frame's buffers stay the application's to reuse once track() returns; these are kept
    // only to show they need not be.
    inputs.emplace_back(ctx(), scene.render(i));
    const FrameResult result = system.track(inputs.back().frame);
    EXPECT_EQ(result.state, TrackingState::tracking) << "frame " << i;
  }
  system.wait_until_mapped();
  EXPECT_EQ(system.map()->keyframes().size(), 3u);
  const eval::AteResult ate = eval::absolute_trajectory_error(test::estimate_of(system), scene.trajectory());
  EXPECT_LT(ate.translation.rmse, 0.03);
}

TEST_F(GpuTest, ADeviceFrameThatCannotBeReadIsRefusedByName) {
  const io::SyntheticScene scene = test::synthetic_room(64, 48, 1);
  System system(ctx(), pyramid_options());
  ApplicationImages images(ctx(), scene.render(0));
  DeviceFrame frame = images.frame;
  frame.depth = VK_NULL_HANDLE;
  try {
    system.process(frame);
    FAIL() << "a frame without a depth buffer was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("camera frame 0"), std::string::npos) << error.what();
  }
  frame = images.frame;
  frame.depth_layout = loss::DepthLayout::uint16;  // with depth_scale 1 it would read metres in units of 1 m
  frame.depth_scale = 0.0f;
  EXPECT_THROW(system.process(frame), std::invalid_argument);
  frame = images.frame;
  frame.intrinsics.fx = 0;
  EXPECT_THROW(system.process(frame), std::invalid_argument);
  EXPECT_EQ(system.frames_processed(), 0u);
  // The stream goes on with a good frame.
  EXPECT_NO_THROW(system.process(images.frame));
  EXPECT_EQ(system.frames_processed(), 1u);
  // A frame to be tracked is refused before its tracking phase is recorded (the phase would
  // have built its pyramid), and the next good one is tracked.
  frame = images.frame;
  frame.depth_row_pitch = 1;
  EXPECT_THROW(system.process(frame), std::invalid_argument);
  EXPECT_EQ(system.frames_processed(), 1u);
  const FrameResult tracked = system.process(images.frame);
  EXPECT_EQ(tracked.state, TrackingState::tracking);
  EXPECT_EQ(system.frames_processed(), 2u);
}

}  // namespace
}  // namespace slaim::slam
