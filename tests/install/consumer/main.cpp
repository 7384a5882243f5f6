#include <cstdio>
#include <filesystem>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/primitives.hpp"
#include "slaim/io/png.hpp"
#include "slaim/io/trajectory.hpp"
#include "slaim/version.hpp"

// slaim::core: a sum on a device slaim makes. slaim::io: a trajectory and an image (the
// image through OpenCV, which io/png.hpp exposes) written and the trajectory read back.
int main() {
  slaim::gpu::Context context;
  slaim::gpu::Buffer values(context, 1024 * sizeof(float), "values");
  std::vector<float> ones(1024, 1.0f);
  values.upload(ones);
  slaim::gpu::Buffer result(context, sizeof(float), "result");
  slaim::gpu::Buffer scratch(context, slaim::gpu::Primitives::reduce_scratch_bytes(1024), "scratch");
  slaim::gpu::Recorder recorder(context);
  slaim::gpu::Primitives primitives(context);
  recorder.begin();
  primitives.reduce_sum(recorder, values, 1024, result, scratch);
  recorder.submit_and_wait();
  float sum = result.download<float>()[0];
  std::printf("slaim %s on %s: sum %.1f\n", slaim::kVersion, context.caps().device_name.c_str(), sum);

  const std::filesystem::path folder = std::filesystem::current_path();
  slaim::io::Trajectory trajectory(3);
  for (size_t i = 0; i < trajectory.size(); ++i) trajectory[i].timestamp = static_cast<double>(i);
  slaim::io::write_tum_trajectory(folder / "trajectory.txt", trajectory);
  const size_t poses = slaim::io::read_tum_trajectory(folder / "trajectory.txt").size();
  slaim::io::write_png_atomically(folder / "image.png", cv::Mat(4, 4, CV_8UC1, cv::Scalar(128)));
  std::printf("io: %zu poses read back, image %s\n", poses,
              std::filesystem::exists(folder / "image.png") ? "written" : "missing");
  return sum == 1024.0f && poses == 3 && std::filesystem::exists(folder / "image.png") ? 0 : 1;
}
