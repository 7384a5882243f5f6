#include <gtest/gtest.h>

#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/error.hpp"
#include "slaim/gpu/recorder.hpp"
#include "support/gpu_test.hpp"

namespace slaim::gpu {
namespace {

using test::GpuTest;

TEST_F(GpuTest, CapabilitiesAreQueried) {
  const Capabilities& caps = ctx().caps();
  EXPECT_FALSE(caps.device_name.empty());
  EXPECT_GE(caps.api_version, VK_API_VERSION_1_1);
  EXPECT_GE(caps.subgroup_size, 1u);
  EXPECT_GE(caps.max_storage_buffer_range, 1u << 27);
  EXPECT_GE(caps.max_push_constant_bytes, 128u);
  EXPECT_GE(caps.max_shared_memory_bytes, 16384u);
  EXPECT_GE(caps.max_workgroup_count[0], 65535u);
  EXPECT_TRUE(ctx().validation_enabled());
}

TEST_F(GpuTest, ValidationMessagesAreRecorded) {
  // A zero-sized buffer breaks a valid-usage rule; the messenger must see it, or a test
  // suite with validation "on" would prove nothing.
  VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  info.size = 0;
  info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
  VkBuffer buffer = VK_NULL_HANDLE;
  VkResult result = ctx().vk().vkCreateBuffer(ctx().device(), &info, nullptr, &buffer);
  if (result == VK_SUCCESS && buffer) ctx().vk().vkDestroyBuffer(ctx().device(), buffer, nullptr);
  auto messages = ctx().take_validation_messages();
  ASSERT_FALSE(messages.empty());
  EXPECT_NE(messages.front().text.find("size"), std::string::npos) << messages.front().text;
}

TEST_F(GpuTest, SynchronizationValidationReportsAMissingBarrier) {
  // Two writes to one buffer with no barrier between them: lavapipe runs them in order, so
  // only synchronization validation can show the race a GPU would have.
  gpu::Buffer buffer(ctx(), 256, "hazard");
  ctx().run_now([&](VkCommandBuffer commands) {
    ctx().vk().vkCmdFillBuffer(commands, buffer.handle(), 0, 256, 1u);
    ctx().vk().vkCmdFillBuffer(commands, buffer.handle(), 0, 256, 2u);
  });
  auto messages = ctx().take_validation_messages();
  ASSERT_FALSE(messages.empty()) << "synchronization validation is off";
  EXPECT_NE(messages.front().text.find("SYNC-HAZARD-WRITE"), std::string::npos) << messages.front().text;
}

TEST_F(GpuTest, DeviceSelectionByIndexAndName) {
  auto devices = list_devices();
  ASSERT_FALSE(devices.empty());
  EXPECT_EQ(select_device(devices, "0"), 0u);
  std::string name = devices[0].caps.device_name;
  EXPECT_EQ(select_device(devices, name.substr(0, 4)), 0u);
  try {
    select_device(devices, "no-such-device-xyz");
    FAIL() << "expected an error";
  } catch (const UnsupportedError& e) {
    std::string text = e.what();
    EXPECT_NE(text.find("no-such-device-xyz"), std::string::npos);
    EXPECT_NE(text.find(name), std::string::npos) << "the error lists the devices there are: " << text;
  }
}

TEST_F(GpuTest, BufferUploadDownloadAndRanges) {
  Buffer buffer(ctx(), 1024, "bytes");
  std::vector<uint32_t> values(256);
  for (uint32_t i = 0; i < 256; ++i) values[i] = i * 7;
  buffer.upload(values);
  EXPECT_EQ(buffer.download<uint32_t>(), values);
  EXPECT_EQ(buffer.download<uint32_t>(10, 3), (std::vector<uint32_t>{70, 77, 84}));
  EXPECT_THROW(buffer.range(1000, 100), std::out_of_range);
  Buffer moved = std::move(buffer);
  EXPECT_FALSE(static_cast<bool>(buffer));
  EXPECT_EQ(moved.download<uint32_t>(255, 1)[0], 255u * 7);
}

TEST_F(GpuTest, RecorderCopyFillAndTimestamps) {
  Buffer a(ctx(), 64, "a"), b(ctx(), 64, "b");
  Recorder recorder(ctx());
  recorder.begin();
  recorder.timestamp("start");
  recorder.fill(a, 0x01020304u);
  recorder.copy(a.range(0, 32), b.range(32, 32));
  recorder.fill(b.range(0, 32), 9u);
  recorder.timestamp("end");
  recorder.submit_and_wait();
  auto out = b.download<uint32_t>();
  EXPECT_EQ(out[0], 9u);
  EXPECT_EQ(out[8], 0x01020304u);
  if (ctx().caps().timestamps) {
    ASSERT_EQ(recorder.timestamps_ms().size(), 2u);
    EXPECT_GE(recorder.timestamps_ms()[1].second, 0.0);
  }
}

TEST_F(GpuTest, RecordedUploadsLandInRecordingOrder) {
  // A phase uploads a new batch into the same buffer before each iteration: every kernel must
  // see the data uploaded just before it, not the last upload of the recording.
  Buffer data(ctx(), 16, "data"), seen(ctx(), 3 * 16, "seen");
  Recorder recorder(ctx());
  for (int pass = 0; pass < 2; ++pass) {  // the staging memory is reused by the next recording
    recorder.begin();
    for (uint32_t i = 0; i < 3; ++i) {
      const std::vector<uint32_t> values(4, 10 * pass + i);
      recorder.upload(data, values);
      recorder.copy(data.range(), seen.range(16 * i, 16));
    }
    // The host may change its copy once it is recorded.
    std::vector<uint32_t> reused(4, 7u);
    recorder.upload(data, reused);
    reused.assign(4, 8u);
    EXPECT_EQ(recorder.staged_bytes(), 4u * 16u);
    recorder.submit_and_wait();
    const auto out = seen.download<uint32_t>();
    for (uint32_t i = 0; i < 3; ++i) EXPECT_EQ(out[4 * i], 10u * pass + i) << "pass " << pass << " upload " << i;
    EXPECT_EQ(data.download<uint32_t>()[3], 7u);
  }
  // More than one staging chunk in one recording, and an upload larger than the buffer.
  Buffer big(ctx(), 3 << 20, "big");
  recorder.begin();
  std::vector<uint8_t> bytes(3 << 20);
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<uint8_t>(i * 7);
  recorder.upload(data, std::vector<uint32_t>(4, 1u));
  recorder.upload(big, bytes);
  recorder.submit_and_wait();
  EXPECT_EQ(big.download<uint8_t>(), bytes);
  recorder.begin();
  EXPECT_THROW(recorder.upload(data, std::vector<uint32_t>(5, 0u)), std::out_of_range);
  recorder.submit_and_wait();
}

TEST_F(GpuTest, MemoryAccountingTracksBuffers) {
  uint64_t before = ctx().allocated_bytes();
  {
    Buffer big(ctx(), 1 << 20, "big");
    EXPECT_GE(ctx().allocated_bytes(), before + (1 << 20));
    EXPECT_GE(ctx().peak_allocated_bytes(), before + (1 << 20));
  }
  EXPECT_EQ(ctx().allocated_bytes(), before);
}

TEST(Embedded, EveryShaderVariantIsEmbedded) {
  auto names = embedded_shader_names();
  for (const char* expected : {"reduce_sum", "scan_blocks", "scan_add", "scatter_add_native", "scatter_add_cas",
                               "dispatch_args", "fill_sequence"})
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
  EXPECT_EQ(embedded_spirv("reduce_sum").at(0), 0x07230203u);  // SPIR-V magic
  EXPECT_THROW(embedded_spirv("missing"), std::invalid_argument);
}

}  // namespace
}  // namespace slaim::gpu
