// Sizes from user input against the device's and the host's limits, before allocation.
#include <gtest/gtest.h>

#include "slaim/gpu/limits.hpp"

namespace {

using slaim::gpu::BufferDemand;
using slaim::gpu::Capabilities;
using slaim::gpu::SizeLimitError;

Capabilities small_device() {
  Capabilities caps;
  caps.device_name = "test device";
  caps.max_storage_buffer_range = 1u << 20;
  caps.max_texel_buffer_elements = 1000;
  caps.device_local_bytes = 3u << 20;
  return caps;
}

std::string message_of(const std::vector<BufferDemand>& demands) {
  try {
    slaim::gpu::check_device_demands(small_device(), demands);
  } catch (const SizeLimitError& e) {
    return e.what();
  }
  return "";
}

TEST(Limits, AcceptsDemandsWithinEveryLimit) {
  EXPECT_EQ(message_of({{"a (setting.a)", 1u << 20, 1000, 2}, {"b", 1000, 0, 1}}), "");
}

TEST(Limits, NamesTheSettingAndTheStorageRange) {
  const std::string message = message_of({{"the hash grid (field.log2_table_size 24)", (1u << 20) + 4, 0, 1}});
  EXPECT_NE(message.find("the hash grid (field.log2_table_size 24)"), std::string::npos) << message;
  EXPECT_NE(message.find("maxStorageBufferRange (1.0 MiB on test device)"), std::string::npos) << message;
}

TEST(Limits, NamesTheSettingAndTheTexelElements) {
  const std::string message = message_of({{"the field's workspace (render.max_samples_per_ray)", 4004, 1001, 1}});
  EXPECT_NE(message.find("render.max_samples_per_ray"), std::string::npos) << message;
  EXPECT_NE(message.find("1001 elements, more than the device's maxTexelBufferElements (1000"), std::string::npos)
      << message;
}

TEST(Limits, CountsCopiesAgainstTheDeviceMemory) {
  // Each buffer fits the storage range; four copies of 1 MiB do not fit 3 MiB.
  const std::string message = message_of({{"the renderer's samples (tracking.rays)", 1u << 20, 0, 4}});
  EXPECT_NE(message.find("4.0 MiB together, more than the device-local memory (3.0 MiB"), std::string::npos) << message;
  EXPECT_NE(message.find("the renderer's samples (tracking.rays) 4.0 MiB"), std::string::npos) << message;
}

TEST(Limits, HostDemandBeyondTheMemoryNamesWhatNeedsIt) {
  EXPECT_NO_THROW(slaim::gpu::check_host_demand(1u << 20, "small", 2u << 20));
  try {
    slaim::gpu::check_host_demand(5ull << 30, "the mesh's density grid (output.mesh_voxel_size)", 4ull << 30);
    ADD_FAILURE() << "no error";
  } catch (const SizeLimitError& e) {
    EXPECT_STREQ(e.what(), "the mesh's density grid (output.mesh_voxel_size) needs 5.0 GiB of host memory, more than "
                           "this machine's 4.0 GiB");
  }
  EXPECT_GT(slaim::gpu::host_memory_bytes(), 0u);
}

}  // namespace
