#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "slaim/field/adam.hpp"
#include "slaim/field/parameter_store.hpp"
#include "support/gpu_test.hpp"

namespace slaim::field {
namespace {

using slaim::test::GpuTest;

std::vector<float> random_values(size_t n, uint32_t seed, float scale = 1.0f) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal;
  std::vector<float> v(n);
  for (float& x : v) x = scale * normal(rng);
  return v;
}

const ParameterGroup kA{"a"}, kB{"b"}, kGrid{"grid"}, kMlp{"mlp"};

TEST_F(GpuTest, ZeroGradientsClearsOneOrAllGroups) {
  ParameterStore store(ctx());
  store.add_group(kA, random_values(10, 2));
  store.add_group(kB, random_values(300, 3));
  store.upload_gradients(kA, random_values(10, 4));
  store.upload_gradients(kB, random_values(300, 5));
  gpu::Recorder recorder(ctx());
  recorder.begin();
  store.record_zero_gradients(recorder, kA);
  recorder.submit_and_wait();
  for (float g : store.download_gradients(kA)) ASSERT_EQ(g, 0.0f);
  EXPECT_EQ(store.download_gradients(kB), random_values(300, 5));
  recorder.begin();
  store.record_zero_gradients(recorder);
  recorder.submit_and_wait();
  for (float g : store.download_gradients(kB)) ASSERT_EQ(g, 0.0f);
  EXPECT_THROW(store.add_group(kA, {1.0f}), std::invalid_argument);
  EXPECT_THROW(store.parameters(ParameterGroup{"missing"}), std::invalid_argument);
  EXPECT_EQ(store.groups(), (std::vector<ParameterGroup>{kA, kB}));
  EXPECT_EQ(store.parameter_count(), 310u);
}

class ParameterFileTest : public GpuTest {
 protected:
  std::filesystem::path dir = std::filesystem::temp_directory_path() / ("slaim_field_" + std::to_string(::getpid()));
  void SetUp() override { std::filesystem::create_directories(dir); }
  void TearDown() override {
    std::filesystem::remove_all(dir);
    GpuTest::TearDown();
  }
  void expect_load_error(ParameterStore& store, const std::filesystem::path& path, const std::string& phrase) {
    try {
      store.load(path);
      ADD_FAILURE() << "load succeeded, expected: " << phrase;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(phrase), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path.filename().string()), std::string::npos) << e.what();
    }
  }
};

TEST_F(ParameterFileTest, SaveLoadRoundTripAndClearErrors) {
  ParameterStore store(ctx());
  store.add_group(kGrid, random_values(5000, 6));
  store.add_group(kMlp, random_values(64, 7));
  store.upload_gradients(kGrid, random_values(5000, 8));
  store.upload_gradients(kMlp, random_values(64, 9));
  Adam adam(ctx(), store);
  adam.add_group(kGrid, {});
  adam.add_group(kMlp, {});
  gpu::Recorder recorder(ctx());
  recorder.begin();
  adam.record_step(recorder);
  recorder.submit_and_wait();
  const auto path = dir / "params.bin";
  store.save(path);
  for (const auto& entry : std::filesystem::directory_iterator(dir)) EXPECT_EQ(entry.path(), path) << "temporary left";

  ParameterStore other(ctx());
  other.add_group(kGrid, std::vector<float>(5000, 0.0f));
  other.add_group(kMlp, std::vector<float>(64, 0.0f));
  other.load(path);
  for (ParameterGroup g : {kGrid, kMlp}) {
    EXPECT_EQ(other.download(g), store.download(g));
    EXPECT_EQ(other.optimiser_steps(g), 1u);
  }

  ParameterStore wrong_shape(ctx());
  wrong_shape.add_group(kGrid, std::vector<float>(4000, 0.0f));
  wrong_shape.add_group(kMlp, std::vector<float>(64, 0.0f));
  expect_load_error(wrong_shape, path, "another shape");

  std::vector<char> bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  auto write = [&](const std::filesystem::path& p, const std::vector<char>& b) {
    std::ofstream out(p, std::ios::binary);
    out.write(b.data(), static_cast<std::streamsize>(b.size()));
  };
  auto flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  write(dir / "flipped.bin", flipped);
  expect_load_error(other, dir / "flipped.bin", "damaged");
  write(dir / "short.bin", std::vector<char>(bytes.begin(), bytes.begin() + bytes.size() / 3));
  expect_load_error(other, dir / "short.bin", "damaged");
  write(dir / "junk.bin", std::vector<char>(100, 'x'));
  expect_load_error(other, dir / "junk.bin", "not a slaim parameter file");
  expect_load_error(other, dir / "missing.bin", "cannot open");
  // A failed load leaves the store as it was.
  EXPECT_EQ(other.download(kGrid), store.download(kGrid));
}

}  // namespace
}  // namespace slaim::field
