#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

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

TEST_F(GpuTest, AdamMatchesHostReferenceAndSkipsFrozenGroups) {
  ParameterStore store(ctx());
  ParameterStore::AdamSettings sparse;
  sparse.skip_zero_gradients = true;
  sparse.learning_rate = 3e-2f;
  const size_t n = 1000;
  auto initial = random_values(n, 1);
  store.add_group("dense", initial, {});
  store.add_group("sparse", initial, sparse);
  store.add_group("frozen", initial, {});
  store.set_frozen("frozen", true);
  std::vector<double> w_dense(initial.begin(), initial.end()), w_sparse = w_dense, m_d(n), v_d(n), m_s(n), v_s(n);
  gpu::Recorder recorder(ctx());
  for (int step = 1; step <= 3; ++step) {
    auto grads = random_values(n, 10 + step);
    for (size_t i = 0; i < n; i += 3) grads[i] = 0.0f;
    for (const char* g : {"dense", "sparse", "frozen"}) store.upload_gradients(g, grads);
    recorder.begin();
    store.record_adam_step(recorder);
    recorder.submit_and_wait();
    auto host_adam = [&](std::vector<double>& w, std::vector<double>& m, std::vector<double>& v,
                         const ParameterStore::AdamSettings& s) {
      for (size_t i = 0; i < n; ++i) {
        if (s.skip_zero_gradients && grads[i] == 0.0f) continue;
        double g = grads[i] + double(s.l2) * w[i];
        m[i] = s.beta1 * m[i] + (1 - s.beta1) * g;
        v[i] = s.beta2 * v[i] + (1 - s.beta2) * g * g;
        double mh = m[i] / (1 - std::pow(double(s.beta1), step)), vh = v[i] / (1 - std::pow(double(s.beta2), step));
        w[i] -= s.learning_rate * mh / (std::sqrt(vh) + s.epsilon);
      }
    };
    host_adam(w_dense, m_d, v_d, {});
    host_adam(w_sparse, m_s, v_s, sparse);
  }
  auto dense = store.download("dense"), sp = store.download("sparse");
  for (size_t i = 0; i < n; ++i) {
    ASSERT_NEAR(dense[i], w_dense[i], 1e-5 * std::max(1.0, std::abs(w_dense[i]))) << i;
    ASSERT_NEAR(sp[i], w_sparse[i], 1e-5 * std::max(1.0, std::abs(w_sparse[i]))) << i;
    if (i % 3 == 0) ASSERT_EQ(sp[i], initial[i]) << "zero gradient moved a sparse entry";
  }
  EXPECT_EQ(store.download("frozen"), initial);
  EXPECT_EQ(store.adam_steps("dense"), 3u);
  EXPECT_EQ(store.adam_steps("frozen"), 0u);
  store.reset_adam("dense");
  EXPECT_EQ(store.adam_steps("dense"), 0u);
  EXPECT_EQ(store.parameter_count(), 3 * n);
}

TEST_F(GpuTest, ZeroGradientsClearsOneOrAllGroups) {
  ParameterStore store(ctx());
  store.add_group("a", random_values(10, 2), {});
  store.add_group("b", random_values(300, 3), {});
  store.upload_gradients("a", random_values(10, 4));
  store.upload_gradients("b", random_values(300, 5));
  gpu::Recorder recorder(ctx());
  recorder.begin();
  store.record_zero_gradients(recorder, "a");
  recorder.submit_and_wait();
  for (float g : store.download_gradients("a")) ASSERT_EQ(g, 0.0f);
  EXPECT_EQ(store.download_gradients("b"), random_values(300, 5));
  recorder.begin();
  store.record_zero_gradients(recorder);
  recorder.submit_and_wait();
  for (float g : store.download_gradients("b")) ASSERT_EQ(g, 0.0f);
  EXPECT_THROW(store.add_group("a", {1.0f}, {}), std::invalid_argument);
  EXPECT_THROW(store.parameters("missing"), std::invalid_argument);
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
  store.add_group("grid", random_values(5000, 6), {});
  store.add_group("mlp", random_values(64, 7), {});
  store.upload_gradients("grid", random_values(5000, 8));
  store.upload_gradients("mlp", random_values(64, 9));
  gpu::Recorder recorder(ctx());
  recorder.begin();
  store.record_adam_step(recorder);
  recorder.submit_and_wait();
  const auto path = dir / "params.bin";
  store.save(path);
  for (const auto& entry : std::filesystem::directory_iterator(dir)) EXPECT_EQ(entry.path(), path) << "temporary left";

  ParameterStore other(ctx());
  other.add_group("grid", std::vector<float>(5000, 0.0f), {});
  other.add_group("mlp", std::vector<float>(64, 0.0f), {});
  other.load(path);
  for (const char* g : {"grid", "mlp"}) {
    EXPECT_EQ(other.download(g), store.download(g));
    EXPECT_EQ(other.adam_steps(g), 1u);
  }

  ParameterStore wrong_shape(ctx());
  wrong_shape.add_group("grid", std::vector<float>(4000, 0.0f), {});
  wrong_shape.add_group("mlp", std::vector<float>(64, 0.0f), {});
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
  EXPECT_EQ(other.download("grid"), store.download("grid"));
}

}  // namespace
}  // namespace slaim::field
