// The first frame sets the scene box; depth that cannot give a sensible one stops the run with
// the setting to look at, before any map is built.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "slaim/io/synthetic.hpp"
#include "slaim/slam/system.hpp"
#include "support/gpu_test.hpp"

namespace slaim::slam {
namespace {

using test::GpuTest;

Frame first_frame() {
  io::SyntheticSceneOptions options;
  options.width = 32;
  options.height = 24;
  options.frames = 1;
  return io::SyntheticScene(options).render(0);
}

void expect_error(System& system, const Frame& frame, std::initializer_list<std::string> parts) {
  try {
    system.process(frame);
    ADD_FAILURE() << "processing the frame did not throw";
  } catch (const std::exception& e) {
    for (const std::string& part : parts) EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
  EXPECT_EQ(system.map(), nullptr);
}

TEST_F(GpuTest, FirstFrameWithoutDepthIsNamed) {
  Frame frame = first_frame();
  std::fill(frame.depth.begin(), frame.depth.end(), 0.0f);
  System system(ctx(), SlamOptions{});
  expect_error(system, frame, {"the first frame", "no valid depth", "dataset.depth_scale"});
}

TEST_F(GpuTest, DepthTenTimesTooLargeNamesTheDepthScale) {
  Frame frame = first_frame();
  for (float& d : frame.depth) d *= 10.0f;
  System system(ctx(), SlamOptions{});
  expect_error(system, frame, {"the first frame", "scene.max_box_side", "dataset.depth_scale", "scene.margin"});
}

TEST_F(GpuTest, TheSyntheticRoomFitsTheDefaultLimit) {
  const Frame frame = first_frame();
  SlamOptions options;
  options.mapping.first_frame_iterations = 1;
  System system(ctx(), options);
  system.process(frame);
  ASSERT_NE(system.map(), nullptr);
  EXPECT_LT(system.map()->box().side(), options.scene.max_box_side);
}

}  // namespace
}  // namespace slaim::slam
