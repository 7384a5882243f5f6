#include <gtest/gtest.h>

#include <bit>
#include <cstring>
#include <random>

#include "support/render_reference.hpp"
#include "slaim/render/renderer.hpp"
#include "support/gpu_test.hpp"

namespace slaim::render {
namespace {

using test::GpuTest;

std::vector<uint32_t> random_bits(size_t words, double p, std::mt19937& rng) {
  std::bernoulli_distribution on(p);
  std::vector<uint32_t> bits(words, 0u);
  for (auto& w : bits)
    for (int b = 0; b < 32; ++b)
      if (on(rng)) w |= 1u << b;
  return bits;
}

void set_forced(OccupancyGrid& grid, const std::vector<uint32_t>& bits) {
  const uint32_t r = grid.resolution();
  grid.clear();
  for (uint32_t z = 0; z < r; ++z)
    for (uint32_t y = 0; y < r; ++y)
      for (uint32_t x = 0; x < r; ++x) {
        const size_t cell = (size_t(z) * r + y) * r + x;
        if ((bits[cell >> 5] >> (cell & 31)) & 1u) grid.mark_cell(x, y, z);
      }
}

TEST(OccupancyReference, CoarseLevelIsTheOrOfItsBlocks) {
  std::mt19937 rng(3);
  const uint32_t r = 32, block = 8, c = 4;
  std::vector<uint32_t> fine(r * r * r / 32, 0u);
  std::vector<bool> expected(c * c * c, false);
  for (int i = 0; i < 20; ++i) {
    uint32_t x = rng() % r, y = rng() % r, z = rng() % r;
    size_t cell = (size_t(z) * r + y) * r + x;
    fine[cell >> 5] |= 1u << (cell & 31);
    expected[(z / block * c + y / block) * c + x / block] = true;
  }
  auto coarse = coarse_occupancy(fine, r, block);
  ASSERT_EQ(coarse.size(), 2u);
  for (uint32_t i = 0; i < c * c * c; ++i) EXPECT_EQ(bool((coarse[i >> 5] >> (i & 31)) & 1u), expected[i]) << i;
  EXPECT_THROW(coarse_occupancy(fine, 30, 8), std::invalid_argument);
}

TEST_F(GpuTest, UploadMakesTheForcedCellsTheMarchersBits) {
  std::mt19937 rng(5);
  OccupancyGrid grid(ctx(), 32);
  set_forced(grid, random_bits(grid.word_count(), 0.002, rng));
  grid.upload();
  EXPECT_EQ(grid.download_bits(), grid.host_bits());
  EXPECT_EQ(grid.download_coarse_bits(), coarse_occupancy(grid.host_bits(), 32, 8));
  EXPECT_GT(grid.occupied_count(), 0u);
}

// Seed, decay, scatter-max, mean threshold with the forced and seen masks, and the coarse
// level, on the device against the plain loops.
TEST_F(GpuTest, DensityUpdateMatchesTheReference) {
  std::mt19937 rng(7);
  const uint32_t r = 32;
  OccupancyGrid grid(ctx(), r);
  const size_t cells = grid.cell_count(), words = grid.word_count();
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  std::vector<float> thickness(cells);
  for (auto& v : thickness) v = u01(rng) < 0.7f ? 0.0f : 0.03f * u01(rng);
  set_forced(grid, random_bits(words, 0.01, rng));
  // Seen: the frustum of a camera at the cube's centre (the box is [-1, 1]^3), part of the grid.
  grid.mark_frustum(Intrinsics{40, 30, 30.0, 30.0, 19.5, 14.5}, Eigen::Isometry3d::Identity(), SceneBox{}, 0.05f, 10.0f);
  auto seen = grid.host_seen_bits();
  auto newly_seen = seen;
  grid.upload();

  // Samples clustered so that many hit the same cells (atomic contention).
  const uint32_t count = 20000;
  std::vector<float> samples(size_t(count) * 4), density(count), dt(count);
  for (uint32_t k = 0; k < count; ++k) {
    bool clustered = k % 3 == 0;
    for (int a = 0; a < 3; ++a) samples[4 * k + a] = clustered ? 0.5f + 0.01f * u01(rng) : u01(rng);
    samples[4 * k + 3] = u01(rng);
    density[k] = k % 97 == 0 ? 0.0f : 200.0f * u01(rng) * u01(rng);
    dt[k] = k % 2 ? 0.0017f : 0.0005f;
  }
  gpu::Buffer sample_buffer(ctx(), samples.size() * 4, "samples"), density_buffer(ctx(), count * 4, "density"),
      dt_buffer(ctx(), count * 4, "dt"), count_buffer(ctx(), 16, "count");
  sample_buffer.upload(samples);
  density_buffer.upload(density);
  dt_buffer.upload(dt);
  count_buffer.upload(std::vector<uint32_t>{count, 0, 0, 0});

  OccupancyUpdate settings;
  settings.seed = 0.02f;
  gpu::Recorder recorder(ctx());
  recorder.begin();
  grid.record_refresh(recorder, settings);  // consumes the seed
  recorder.submit_and_wait();
  std::vector<float> seeded(cells, 0.0f);
  reference::occupancy_seed(seeded, newly_seen, settings.seed);
  ASSERT_EQ(grid.download_thickness(), seeded);
  // A mixed state to update from.
  grid.upload_thickness(thickness);

  recorder.begin();
  grid.record_update(recorder, sample_buffer, density_buffer, dt_buffer, count_buffer, settings);
  recorder.submit_and_wait();
  reference::occupancy_decay(thickness, settings.decay);
  reference::occupancy_scatter(thickness, samples, density, dt, r);
  auto got = grid.download_thickness();
  ASSERT_EQ(got.size(), thickness.size());
  size_t changed = 0;
  for (size_t c = 0; c < cells; ++c) {
    ASSERT_EQ(std::bit_cast<uint32_t>(got[c]), std::bit_cast<uint32_t>(thickness[c])) << "cell " << c;
    changed += thickness[c] > 0.03f * settings.decay;
  }
  EXPECT_GT(changed, 100u);

  const double mean = reference::occupancy_mean(thickness);
  const float device_sum = grid.download_thickness_sum();
  EXPECT_NEAR(device_sum / double(cells), mean, 1e-5 * mean);
  const float threshold = std::min(settings.threshold_cap, device_sum * (1.0f / float(cells)));
  auto expected_bits = reference::occupancy_bits(thickness, threshold, grid.host_bits(), seen);
  EXPECT_EQ(grid.download_bits(), expected_bits);
  size_t occupied = 0;
  for (uint32_t w : expected_bits) occupied += std::popcount(w);
  EXPECT_GT(occupied, grid.occupied_count());  // density adds cells beyond the forced ones
  EXPECT_LT(occupied, cells);
  EXPECT_EQ(grid.download_coarse_bits(), coarse_occupancy(expected_bits, r, 8));
}

TEST_F(GpuTest, UnseenCellsStayEmptyAndForcedCellsStayOccupied) {
  const uint32_t r = 16;
  OccupancyGrid grid(ctx(), r);
  // A camera at the cube's centre looking along +z with a narrow field of view sees a cone.
  Intrinsics k{20, 20, 100.0, 100.0, 9.5, 9.5};
  SceneBox box;  // [-1, 1]^3
  grid.mark_frustum(k, Eigen::Isometry3d::Identity(), box, 0.05f, 10.0f);
  grid.mark_cell(0, 0, 0);  // forced, outside the frustum
  grid.upload();
  gpu::Recorder recorder(ctx());
  recorder.begin();
  grid.record_refresh(recorder, OccupancyUpdate{});
  recorder.submit_and_wait();
  auto bits = grid.download_bits();
  auto bit = [&](uint32_t x, uint32_t y, uint32_t z) {
    size_t c = (size_t(z) * r + y) * r + x;
    return bool((bits[c >> 5] >> (c & 31)) & 1u);
  };
  EXPECT_TRUE(grid.seen(8, 8, 14));    // ahead of the camera on its axis
  EXPECT_TRUE(bit(8, 8, 14));          // seeded above the threshold
  EXPECT_FALSE(grid.seen(8, 8, 2));    // behind it
  EXPECT_FALSE(bit(8, 8, 2));
  EXPECT_FALSE(grid.seen(1, 8, 14));   // far off the axis of a narrow view
  EXPECT_FALSE(bit(1, 8, 14));
  EXPECT_TRUE(bit(0, 0, 0));
  // The frustum test against projection of the cell centres: every seen cell's centre is
  // within a cell's reach of the image, and every cell whose centre projects inside is seen.
  const double cell = box.side() / r;
  for (uint32_t z = 0; z < r; ++z)
    for (uint32_t y = 0; y < r; ++y)
      for (uint32_t x = 0; x < r; ++x) {
        Eigen::Vector3d c = box.minimum + (Eigen::Vector3d(x, y, z) + Eigen::Vector3d::Constant(0.5)) * cell;
        if (c.z() <= cell) continue;
        double u = k.fx * c.x() / c.z() + k.cx, v = k.fy * c.y() / c.z() + k.cy;
        bool inside = u >= -0.5 && u <= k.width - 0.5 && v >= -0.5 && v <= k.height - 0.5;
        if (inside) EXPECT_TRUE(grid.seen(x, y, z)) << x << " " << y << " " << z;
        double reach = k.fx * cell / c.z();
        bool near = u >= -0.5 - reach && u <= k.width - 0.5 + reach && v >= -0.5 - reach && v <= k.height - 0.5 + reach;
        if (!near) EXPECT_FALSE(grid.seen(x, y, z)) << x << " " << y << " " << z;
      }
}

TEST_F(GpuTest, DecayCarvesCellsTheFieldLeavesEmpty) {
  // No samples: seeded cells decay by 0.95 per update and leave once below the cap (one dense
  // cell keeps the mean above it); the forced cell and the dense cell remain.
  const uint32_t r = 16;
  OccupancyGrid grid(ctx(), r);
  std::vector<float> thickness(grid.cell_count(), 0.0f);
  thickness[(10 * r + 10) * r + 10] = 100.0f;
  grid.upload_thickness(thickness);
  grid.mark_all_seen();
  grid.mark_cell(3, 4, 5);
  grid.upload();
  gpu::Buffer samples(ctx(), 16, "samples"), density(ctx(), 16, "density"), dt(ctx(), 16, "dt"),
      count(ctx(), 16, "count");
  count.upload(std::vector<uint32_t>{0, 0, 0, 0});
  OccupancyUpdate settings;  // seed 0.02, decay 0.95, cap 0.01: 0.02 * 0.95^13 > 0.01 > 0.02 * 0.95^14
  gpu::Recorder recorder(ctx());
  auto occupied = [&] {
    size_t n = 0;
    for (uint32_t w : grid.download_bits()) n += std::popcount(w);
    return n;
  };
  recorder.begin();
  grid.record_refresh(recorder, settings);
  recorder.submit_and_wait();
  EXPECT_EQ(occupied(), grid.cell_count());
  for (int update = 1; update <= 14; ++update) {
    recorder.begin();
    grid.record_update(recorder, samples, density, dt, count, settings);
    recorder.submit_and_wait();
    if (update == 13) EXPECT_EQ(occupied(), grid.cell_count());
  }
  EXPECT_EQ(occupied(), 2u);
  auto bits = grid.download_bits();
  EXPECT_EQ(grid.download_coarse_bits(), coarse_occupancy(bits, r, 8));
  auto coarse = grid.download_coarse_bits();
  EXPECT_EQ(std::popcount(coarse[0]), 2);  // (0,0,0) and (1,1,1) of the 2^3 coarse cells
}

}  // namespace
}  // namespace slaim::render
