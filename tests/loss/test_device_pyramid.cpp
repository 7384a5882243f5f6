#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "pyramid_test_support.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/loss/device_pyramid.hpp"
#include "slaim/shaders/frames.h"
#include "support/gpu_test.hpp"

namespace slaim::loss {
namespace {

using slaim::test::GpuTest;
using test::random_frame;

void expect_same_pyramid(const std::vector<ImageLevel>& device, const std::vector<ImageLevel>& host) {
  ASSERT_EQ(device.size(), host.size());
  for (size_t l = 0; l < host.size(); ++l) {
    ASSERT_EQ(device[l].width, host[l].width) << "level " << l;
    ASSERT_EQ(device[l].height, host[l].height) << "level " << l;
    double worst_colour = 0;
    for (size_t i = 0; i < host[l].rgb.size(); ++i)
      worst_colour = std::max(worst_colour, double(std::abs(device[l].rgb[i] - host[l].rgb[i])));
    EXPECT_LT(worst_colour, 2e-6) << "level " << l;
    // The median picks one of the inputs: the same one, exactly.
    for (size_t i = 0; i < host[l].depth.size(); ++i)
      ASSERT_EQ(device[l].depth[i], host[l].depth[i]) << "level " << l << " pixel " << i;
  }
}

TEST_F(GpuTest, DevicePyramidOfAHostFrameEqualsTheHostPyramid) {
  const Frame frame = random_frame(37, 29, 3);
  DevicePyramid pyramid(ctx(), 37, 29, 3);
  gpu::Recorder recorder(ctx());
  recorder.begin();
  pyramid.record_build(recorder, frame);
  recorder.submit_and_wait();
  expect_same_pyramid(pyramid.download(), build_pyramid(frame, 3));
  size_t valid = 0;
  for (float d : frame.depth) valid += d > 0;
  EXPECT_EQ(pyramid.valid_depth_pixels(), valid);
}

// An application's layout: RGBA with padded rows at an odd offset, depth in millimetre-like
// uint16 units with padded rows, and float depth with NaN and negative values meaning "none".
TEST_F(GpuTest, DevicePyramidReadsTheApplicationsLayouts) {
  const uint32_t w = 21, h = 13;
  Frame frame = random_frame(w, h, 5);
  for (auto& d : frame.depth) d = std::round(d * 5000.0f) / 5000.0f;  // representable in uint16 units
  const std::vector<ImageLevel> expected = build_pyramid(frame, 2);

  const uint32_t colour_pitch = w * 4 + 12, colour_offset = 7, depth_pitch = w * 2 + 6, depth_offset = 10;
  std::vector<uint8_t> colour(colour_offset + colour_pitch * h, 0xAB);
  std::vector<uint8_t> depth(depth_offset + depth_pitch * h + 2, 0xCD);
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x) {
      const size_t i = size_t(y) * w + x;
      uint8_t* c = &colour[colour_offset + y * colour_pitch + 4 * x];
      c[0] = frame.rgb[3 * i];
      c[1] = frame.rgb[3 * i + 1];
      c[2] = frame.rgb[3 * i + 2];
      c[3] = 17;
      const uint16_t units = static_cast<uint16_t>(std::lround(frame.depth[i] * 5000.0f));
      std::memcpy(&depth[depth_offset + y * depth_pitch + 2 * x], &units, 2);
    }
  gpu::Buffer colour_buffer(ctx(), (colour.size() + 3) / 4 * 4, "application colour");
  gpu::Buffer depth_buffer(ctx(), (depth.size() + 3) / 4 * 4, "application depth");
  colour_buffer.upload(colour.data(), colour.size());
  depth_buffer.upload(depth.data(), depth.size());
  // Bound through adopted handles, as an application's buffers would be.
  const gpu::Buffer colour_adopted = gpu::Buffer::adopted(ctx(), colour_buffer.handle(), colour_buffer.size(), "adopted colour");
  const gpu::Buffer depth_adopted = gpu::Buffer::adopted(ctx(), depth_buffer.handle(), depth_buffer.size(), "adopted depth");

  DeviceImages images;
  images.colour = colour_adopted.range(colour_offset);
  images.colour_layout = ColourLayout::rgba8;
  images.colour_row_pitch = colour_pitch;
  images.depth = depth_adopted.range(depth_offset);
  images.depth_layout = DepthLayout::uint16;
  images.depth_row_pitch = depth_pitch;
  images.depth_scale = 1.0f / 5000.0f;
  DevicePyramid pyramid(ctx(), w, h, 2);
  gpu::Recorder recorder(ctx());
  recorder.begin();
  pyramid.record_build(recorder, images);
  recorder.submit_and_wait();
  std::vector<ImageLevel> device = pyramid.download();
  // uint16 units times the scale in float: within a rounding of the host's depth.
  for (size_t l = 0; l < device.size(); ++l)
    for (size_t i = 0; i < device[l].depth.size(); ++i) {
      ASSERT_NEAR(device[l].depth[i], expected[l].depth[i], 2e-7) << "level " << l << " pixel " << i;
      device[l].depth[i] = expected[l].depth[i];
    }
  expect_same_pyramid(device, expected);

  // Float depth: NaN, infinity and negative values are no measurement.
  std::vector<float> float_depth = frame.depth;
  float_depth[0] = std::numeric_limits<float>::quiet_NaN();
  float_depth[1] = -1.0f;
  float_depth[2] = std::numeric_limits<float>::infinity();
  gpu::Buffer float_buffer(ctx(), float_depth.size() * 4, "float depth");
  float_buffer.upload(float_depth);
  images.depth = float_buffer.range();
  images.depth_layout = DepthLayout::float32_metres;
  images.depth_row_pitch = 0;
  recorder.begin();
  pyramid.record_build(recorder, images);
  recorder.submit_and_wait();
  const std::vector<ImageLevel> level0 = pyramid.download();
  EXPECT_EQ(level0[0].depth[0], 0.0f);
  EXPECT_EQ(level0[0].depth[1], 0.0f);
  EXPECT_EQ(level0[0].depth[2], 0.0f);
  EXPECT_EQ(level0[0].depth[3], frame.depth[3]);
}

TEST_F(GpuTest, DevicePyramidRefusesImagesThatDoNotFitTheirRanges) {
  DevicePyramid pyramid(ctx(), 16, 8, 1);
  gpu::Buffer small(ctx(), 16 * 8 * 4 - 4, "short");
  DeviceImages images;
  images.colour = small.range();
  images.depth = small.range();
  gpu::Recorder recorder(ctx());
  recorder.begin();
  EXPECT_THROW(pyramid.record_build(recorder, images), std::invalid_argument);
  images.colour_layout = ColourLayout::rgb8;
  images.depth_layout = DepthLayout::uint16;
  images.depth_scale = 0.0f;
  EXPECT_THROW(pyramid.record_build(recorder, images), std::invalid_argument);
  images.depth_scale = 0.001f;
  images.depth_row_pitch = 33;  // odd: uint16 rows must stay aligned
  EXPECT_THROW(pyramid.record_build(recorder, images), std::invalid_argument);
  Frame wrong = random_frame(15, 8, 1);
  EXPECT_THROW(pyramid.record_build(recorder, wrong), std::invalid_argument);
}

// The device draw equals its host reference position by position, and its counts do too.
TEST_F(GpuTest, DevicePatchDrawEqualsItsHostReference) {
  const Frame frame = random_frame(64, 48, 9);
  DevicePyramid pyramid(ctx(), 64, 48, 2);
  gpu::Buffer requests(ctx(), 4096 * 16, "requests"), targets(ctx(), 256 * 16, "targets"), counts(ctx(), 16, "counts");
  gpu::Buffer multiplicity(ctx(), 4096 * 4, "multiplicity");
  gpu::Recorder recorder(ctx());
  // Lone pixels at each level, then tiles (level 1: 3 x 3, level 2: 2 x 2 and 3 x 3; their fields
  // overlap, so a tile's rays are fewer than its positions).
  for (const PatchDraw draw : {PatchDraw{0, 200, 0, 11, 1, 0}, PatchDraw{1, 30, 3, 11, 2, 3}, PatchDraw{2, 7, 4, 12, 1, 0},
                               PatchDraw{1, 45, 2, 11, 3, 1, 3}, PatchDraw{2, 12, 0, 13, 1, 0, 2},
                               PatchDraw{2, 9, 1, 13, 2, 2, 3}}) {
    SCOPED_TRACE("level " + std::to_string(draw.level) + ", tiles of " + std::to_string(draw.tile));
    recorder.begin();
    pyramid.record_build(recorder, frame);
    recorder.fill(counts.range(0, 8), 0u);
    pyramid.record_sample_patches(recorder, draw, requests.range(), multiplicity.range(), targets.range(), counts.range(0, 8));
    recorder.submit_and_wait();
    const std::vector<ImageLevel> host = pyramid.download();
    const PatchBatch expected =
        sample_patches_on_counter(host, draw.level, draw.patches, draw.border, draw.seed, draw.phase, draw.slot, draw.tile);
    ASSERT_EQ(expected.patch_count(), draw.patches);
    const TileLayout layout = tile_layout(draw.level, draw.tile);
    ASSERT_EQ(expected.ray_count(), draw.patches / layout.patches_per_tile() * layout.rays_per_tile());
    ASSERT_EQ(expected.patch_ray_count(), draw.patches * layout.side * layout.side);
    const std::vector<float> got_requests = requests.download<float>(0, expected.requests.size());
    const std::vector<float> got_targets = targets.download<float>(0, expected.targets.size());
    for (size_t i = 0; i < expected.requests.size(); ++i)
      ASSERT_EQ(std::memcmp(&got_requests[i], &expected.requests[i], 4), 0) << "request float " << i;
    EXPECT_EQ(got_targets, expected.targets);
    EXPECT_EQ(multiplicity.download<uint32_t>(0, expected.ray_count()), ray_multiplicities(expected));
    const std::vector<uint32_t> got_counts = counts.download<uint32_t>(0, 2);
    EXPECT_EQ(got_counts[0], expected.valid_depth_patches);
    EXPECT_EQ(got_counts[1], expected.valid_depth_rays);
    // Every patch's field inside the image and the border.
    for (size_t r = 0; r < expected.ray_count(); ++r) {
      EXPECT_GE(expected.requests[4 * r], float(draw.border));
      EXPECT_LE(expected.requests[4 * r], float(63 - draw.border));
      EXPECT_GE(expected.requests[4 * r + 1], float(draw.border));
      EXPECT_LE(expected.requests[4 * r + 1], float(47 - draw.border));
    }
  }
}

// The host reference's tiles are the loss pixels they hold, each with its own receptive field:
// expanded, a tile of 3 x 3 at level 1 is nine lone pixels at its neighbouring positions, and
// each of its rays is used by as many positions as the pixels whose fields cover it.
TEST(DevicePatchDraw, ATileIsItsAdjacentPixelsSharingRays) {
  const std::vector<ImageLevel> pyramid = build_pyramid(random_frame(64, 48, 2), 2);
  for (const uint32_t level : {1u, 2u}) {
    SCOPED_TRACE("level " + std::to_string(level));
    const TileLayout layout = tile_layout(level, 3);
    const PatchBatch tiled = sample_patches_on_counter(pyramid, level, 18, 0, 5, 7, 0, 3);
    const PatchBatch expanded = expand_shared_rays(tiled);
    const uint32_t per_patch = layout.side * layout.side;
    for (uint32_t t = 0; t < 2; ++t) {
      const float* origin = &expanded.requests[4 * size_t(9 * t) * per_patch];
      for (uint32_t j = 0; j < 3; ++j)
        for (uint32_t i = 0; i < 3; ++i) {
          const float* field = &expanded.requests[4 * size_t(9 * t + 3 * j + i) * per_patch];
          for (uint32_t k = 0; k < per_patch; ++k) {
            ASSERT_EQ(field[4 * k], origin[4 * k] + float(i * layout.stride)) << t << " " << j << " " << i << " " << k;
            ASSERT_EQ(field[4 * k + 1], origin[4 * k + 1] + float(j * layout.stride)) << t << " " << j << " " << i << " " << k;
          }
          const int x = int(origin[4 * (per_patch / 2)] / layout.stride) + int(i);
          const int y = int(origin[4 * (per_patch / 2) + 1] / layout.stride) + int(j);
          const size_t target = size_t(y) * pyramid[level].width + x;
          ASSERT_EQ(tiled.targets[4 * (9 * t + 3 * j + i)], pyramid[level].rgb[3 * target]);
          ASSERT_EQ(tiled.targets[4 * (9 * t + 3 * j + i) + 3], pyramid[level].depth[target]);
        }
    }
    EXPECT_EQ(tiled.ray_count(), 2 * layout.rays_per_tile());
    const std::vector<uint32_t> uses = ray_multiplicities(tiled);  // also checks every ray is used
    // The centre ray of a tile of 3 lies in all nine fields at level 1 (stride 2, side 5).
    if (level == 1) EXPECT_EQ(uses[layout.ray_side * (layout.ray_side / 2) + layout.ray_side / 2], 9u);
  }
  EXPECT_THROW(sample_patches_on_counter(pyramid, 1, 10, 0, 5, 7, 0, 3), std::invalid_argument) << "not whole tiles";
  EXPECT_THROW(sample_patches_on_counter(pyramid, 2, 100, 0, 5, 7, 0, 10), std::invalid_argument) << "tile taller than the image";
}

// A draw after other patches of the batch writes after them and leaves them alone; a copy of a
// pyramid is the pyramid, and a copy between pyramids of other shapes is refused.
TEST_F(GpuTest, DrawsFollowTheirBatchsEarlierPatchesAndCopiesAreExact) {
  const Frame frame = random_frame(64, 48, 4);
  const std::unique_ptr<DevicePyramid> pyramid = DevicePyramid::built(ctx(), frame, 1);
  DevicePyramid copy(ctx(), 64, 48, 1);
  gpu::Buffer requests(ctx(), 4096 * 16, "requests"), targets(ctx(), 256 * 16, "targets"), counts(ctx(), 16, "counts");
  gpu::Buffer multiplicity(ctx(), 4096 * 4, "multiplicity");
  const PatchDraw before{1, 20, 0, 3, 7, 0}, after{1, 12, 2, 3, 8, 1};
  gpu::Recorder recorder(ctx());
  recorder.begin();
  copy.record_copy(recorder, *pyramid);
  recorder.fill(requests.range(), 0u);
  recorder.fill(counts.range(0, 8), 0u);
  pyramid->record_sample_patches(recorder, before, requests.range(), multiplicity.range(), targets.range(), counts.range(0, 8));
  copy.record_sample_patches(recorder, after, requests.range(), multiplicity.range(), targets.range(), counts.range(0, 8),
                             before.patches);
  recorder.submit_and_wait();
  const std::vector<ImageLevel> host = pyramid->download();
  const std::vector<ImageLevel> copied = copy.download();
  for (size_t l = 0; l < host.size(); ++l) {
    EXPECT_EQ(copied[l].rgb, host[l].rgb) << "level " << l;
    EXPECT_EQ(copied[l].depth, host[l].depth) << "level " << l;
  }
  EXPECT_EQ(copy.valid_depth_pixels(), pyramid->valid_depth_pixels());
  const PatchBatch a = sample_patches_on_counter(host, 1, before.patches, 0, before.seed, before.phase, 0);
  const PatchBatch b = sample_patches_on_counter(host, 1, after.patches, after.border, after.seed, after.phase, 1);
  std::vector<float> expected = a.requests;
  expected.insert(expected.end(), b.requests.begin(), b.requests.end());
  const std::vector<float> got = requests.download<float>(0, expected.size() + 4);
  for (size_t i = 0; i < expected.size(); ++i) ASSERT_EQ(std::memcmp(&got[i], &expected[i], 4), 0) << "request float " << i;
  for (size_t i = expected.size(); i < got.size(); ++i) EXPECT_EQ(got[i], 0.0f) << "nothing past the batch";
  std::vector<float> expected_targets = a.targets;
  expected_targets.insert(expected_targets.end(), b.targets.begin(), b.targets.end());
  EXPECT_EQ(targets.download<float>(0, expected_targets.size()), expected_targets);
  const std::vector<uint32_t> got_counts = counts.download<uint32_t>(0, 2);
  EXPECT_EQ(got_counts[0], a.valid_depth_patches + b.valid_depth_patches);
  EXPECT_EQ(got_counts[1], a.valid_depth_rays + b.valid_depth_rays);

  recorder.begin();
  // The buffers hold 4096 positions: 163 patches of 25 after 1 more do not fit.
  EXPECT_THROW(pyramid->record_sample_patches(recorder, PatchDraw{1, 163, 0, 3, 9, 0}, requests.range(), multiplicity.range(),
                                              targets.range(), counts.range(0, 8), 1),
               std::invalid_argument);
  DevicePyramid other_shape(ctx(), 64, 48, 2);
  EXPECT_THROW(other_shape.record_copy(recorder, *pyramid), std::invalid_argument);
  recorder.submit_and_wait();
}

// Another phase draws other pixels; the same phase, the same ones; and the draw spreads over
// the whole region rather than a corner of it.
TEST(DevicePatchDraw, PhasesDrawIndependentUniformPixels) {
  const Frame frame = random_frame(64, 48, 2);
  const std::vector<ImageLevel> pyramid = build_pyramid(frame, 0);
  const PatchBatch a = sample_patches_on_counter(pyramid, 0, 300, 0, 7, 1);
  const PatchBatch again = sample_patches_on_counter(pyramid, 0, 300, 0, 7, 1);
  const PatchBatch b = sample_patches_on_counter(pyramid, 0, 300, 0, 7, 2);
  EXPECT_EQ(a.requests, again.requests);
  size_t same = 0;
  double mean_u = 0, mean_v = 0;
  for (size_t r = 0; r < a.ray_count(); ++r) {
    same += a.requests[4 * r] == b.requests[4 * r] && a.requests[4 * r + 1] == b.requests[4 * r + 1];
    mean_u += a.requests[4 * r] / a.ray_count();
    mean_v += a.requests[4 * r + 1] / a.ray_count();
  }
  // Ray n of either phase lies in the same stratum of about 10 pixels (20 x 15 strata): about
  // 30 of 300 agree by chance.
  EXPECT_LT(same, 60u);
  EXPECT_NEAR(mean_u, 31.5, 1.0);
  EXPECT_NEAR(mean_v, 23.5, 1.0);
}

// Over every draw value of a whole round of strata, each pixel of the region comes out equally
// often, as from a uniform draw, whatever the counts and the grid; the tiles past the last whole
// round draw uniformly.
TEST(DevicePatchDraw, StratifiedDrawsGiveEveryPixelTheSameChance) {
  struct Case {
    uint32_t tiles, x_count, y_count;
  };
  for (const Case c : {Case{12, 7, 5}, Case{30, 13, 9}, Case{50, 10, 3}, Case{7, 4, 4}, Case{100, 6, 5}}) {
    const StratumGrid grid = stratum_grid(tile_layout(0, 1), c.tiles, c.x_count, c.y_count);
    SCOPED_TRACE(std::to_string(c.tiles) + " tiles over " + std::to_string(c.x_count) + " x " + std::to_string(c.y_count) +
                 ": " + std::to_string(grid.cells_x) + " x " + std::to_string(grid.cells_y) + " strata");
    const uint32_t strata = grid.cells_x * grid.cells_y;
    ASSERT_GE(strata, 1u);
    ASSERT_LE(strata, c.tiles);
    ASSERT_LE(grid.cells_x, c.x_count);
    ASSERT_LE(grid.cells_y, c.y_count);
    std::vector<uint64_t> hits(size_t(c.x_count) * c.y_count, 0);
    for (uint32_t n = 0; n < strata; ++n)
      for (uint32_t dx = 0; dx < c.x_count; ++dx)
        for (uint32_t dy = 0; dy < c.y_count; ++dy) {
          const uint32_t x = shaders::slaim_stratified_offset(n, c.tiles, grid.cells_x, grid.cells_y, 0, dx, c.x_count);
          const uint32_t y = shaders::slaim_stratified_offset(n, c.tiles, grid.cells_x, grid.cells_y, 1, dy, c.y_count);
          ASSERT_LT(x, c.x_count);
          ASSERT_LT(y, c.y_count);
          ++hits[size_t(y) * c.x_count + x];
        }
    for (size_t i = 0; i < hits.size(); ++i) ASSERT_EQ(hits[i], uint64_t(strata)) << "pixel " << i;
    // A tile past the last whole round is the draw itself.
    const uint32_t past = c.tiles / strata * strata;
    if (past < c.tiles) {
      EXPECT_EQ(shaders::slaim_stratified_offset(past, c.tiles, grid.cells_x, grid.cells_y, 0, 12345u, c.x_count), 12345u % c.x_count);
      EXPECT_EQ(shaders::slaim_stratified_offset(past, c.tiles, grid.cells_x, grid.cells_y, 1, 6789u, c.y_count), 6789u % c.y_count);
    }
  }
  // Tiles of more than one ray draw uniformly.
  const StratumGrid patches = stratum_grid(tile_layout(1, 1), 100, 30, 20);
  EXPECT_EQ(patches.cells_x * patches.cells_y, 0u);
  EXPECT_EQ(shaders::slaim_stratified_offset(3, 100, 0, 0, 0, 77u, 30), 77u % 30);
}

// A round of lone rays puts one ray in each stratum, and consecutive rays are neighbours in the
// image (serpentine rows), where uniform draws would put them a third of the image apart.
TEST(DevicePatchDraw, ConsecutiveLoneRaysAreNeighbours) {
  const std::vector<ImageLevel> pyramid = build_pyramid(random_frame(64, 48, 5), 0);
  const uint32_t tiles = 300;
  const PatchBatch batch = sample_patches_on_counter(pyramid, 0, tiles, 0, 3, 4);
  const StratumGrid grid = stratum_grid(tile_layout(0, 1), tiles, 64, 48);
  ASSERT_EQ(grid.cells_x * grid.cells_y, tiles);  // 20 x 15
  double mean_step = 0;
  for (uint32_t r = 0; r < tiles; ++r) {
    const uint32_t u = uint32_t(batch.requests[4 * r]), v = uint32_t(batch.requests[4 * r + 1]);
    // Stratum (column, row) spans the pixels column * 64 / 20 .. ((column + 1) * 64 - 1) / 20.
    const uint32_t row = r / grid.cells_x, column = row % 2 == 0 ? r % grid.cells_x : grid.cells_x - 1 - r % grid.cells_x;
    EXPECT_GE(u, column * 64 / grid.cells_x) << "ray " << r;
    EXPECT_LE(u, ((column + 1) * 64 - 1) / grid.cells_x) << "ray " << r;
    EXPECT_GE(v, row * 48 / grid.cells_y) << "ray " << r;
    EXPECT_LE(v, ((row + 1) * 48 - 1) / grid.cells_y) << "ray " << r;
    if (r > 0)
      mean_step += std::hypot(batch.requests[4 * r] - batch.requests[4 * r - 4],
                              batch.requests[4 * r + 1] - batch.requests[4 * r - 3]) /
                   (tiles - 1);
  }
  // Strata are 3.2 pixels wide: steps of about that within a row, 3.2 down at a row's end.
  EXPECT_LT(mean_step, 6.0);
}

}  // namespace
}  // namespace slaim::loss
