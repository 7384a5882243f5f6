// TUM trajectories (groundtruth.txt, slaim's trajectory.txt), then sorted and interpolated as
// the TUM loader pairs them with frames.
#include <algorithm>

#include "fuzz_input.hpp"
#include "slaim/io/dataset.hpp"
#include "slaim/io/trajectory.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace slaim;
  const std::filesystem::path path = fuzz::write_input(data, size, "groundtruth.txt");
  fuzz::expect_parsed_or_rejected(path.string(), [&] {
    io::Trajectory trajectory = io::read_tum_trajectory(path);
    std::stable_sort(trajectory.begin(), trajectory.end(),
                     [](const io::StampedPose& a, const io::StampedPose& b) { return a.timestamp < b.timestamp; });
    for (const io::StampedPose& pose : trajectory)
      for (double offset : {-0.01, 0.0, 0.005})
        if (auto p = io::interpolate_pose(trajectory, pose.timestamp + offset, 0.04); p && !p->matrix().allFinite())
          fuzz::fail("a finite trajectory interpolated to a non-finite pose");
  });
  return 0;
}
