#include <cstdio>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/primitives.hpp"
#include "slaim/version.hpp"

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
  return sum == 1024.0f ? 0 : 1;
}
