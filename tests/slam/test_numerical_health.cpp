// The map's parameter check: a NaN or an infinity in any group the optimisation changes is
// seen at the end of a phase, wherever it sits, while a healthy map passes.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "slam_test_support.hpp"
#include "slaim/slam/map.hpp"
#include "support/gpu_test.hpp"

namespace slaim::slam {
namespace {

using slaim::test::GpuTest;

bool check(Map& map) {
  gpu::Recorder& recorder = map.recorder();
  recorder.begin();
  map.record_parameter_check(recorder);
  recorder.submit_and_wait();
  return map.parameters_finite();
}

TEST_F(GpuTest, TheParameterCheckFindsANonFiniteValueInEveryGroup) {
  const SlamOptions options = test::read_options(io::Config::load(test::configs_folder() / "ci.yaml"));
  render::SceneBox box;
  box.minimum = Eigen::Vector3d(-1, -1, -1);
  box.maximum = Eigen::Vector3d(1, 1, 1);
  Map map(ctx(), options, box);
  EXPECT_TRUE(check(map));
  const float bad_values[] = {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                              -std::numeric_limits<float>::infinity()};
  for (field::ParameterGroup group : {field::kHashGrid, field::kGeometryMlp, field::kColourMlp, kPoseOffsets, kTrackingPose}) {
    const std::vector<float> healthy = map.store().download(group);
    for (float bad : bad_values) {
      std::vector<float> broken = healthy;
      broken[broken.size() - 1 - broken.size() / 3] = bad;  // neither the first nor the last value
      map.store().upload(group, broken);
      EXPECT_FALSE(check(map)) << group.name() << " holding " << bad;
    }
    map.store().upload(group, healthy);
    EXPECT_TRUE(check(map)) << group.name() << " restored";
  }
}

}  // namespace
}  // namespace slaim::slam
