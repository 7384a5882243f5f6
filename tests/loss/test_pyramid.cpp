#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <bit>
#include <random>
#include <set>

#include "pyramid_test_support.hpp"
#include "slaim/loss/pyramid.hpp"

namespace slaim::loss {
namespace {

using test::random_frame;

TEST(Pyramid, ReceptiveFieldSidesMatchThePaper) {
  EXPECT_EQ(receptive_field_side(0), 1u);
  EXPECT_EQ(receptive_field_side(1), 5u);
  EXPECT_EQ(receptive_field_side(2), 13u);
  EXPECT_EQ(receptive_field_side(3), 29u);
  for (uint32_t l = 0; l <= 3; ++l) {
    auto k = composed_kernel(l);
    EXPECT_EQ(k.size(), receptive_field_side(l));
    double sum = 0;
    for (double w : k) sum += w;
    EXPECT_NEAR(sum, 1.0, 1e-12);
  }
}

TEST(Pyramid, ColourReduceMatchesCvPyrDownOnInteriorPixels) {
  Frame frame = random_frame(64, 48, 1);
  auto pyramid = build_pyramid(frame, 2);
  cv::Mat image(48, 64, CV_32FC3);
  for (int i = 0; i < 64 * 48 * 3; ++i) reinterpret_cast<float*>(image.data)[i] = frame.rgb[i] / 255.0f;
  cv::Mat down1, down2;
  cv::pyrDown(image, down1);
  cv::pyrDown(down1, down2);
  for (auto [level, reference] : {std::pair{1, &down1}, std::pair{2, &down2}}) {
    const ImageLevel& ours = pyramid[level];
    ASSERT_EQ(int(ours.width), reference->cols);
    ASSERT_EQ(int(ours.height), reference->rows);
    // cv::pyrDown's borders are reflect-101 like ours; compare everywhere.
    for (int y = 0; y < reference->rows; ++y)
      for (int x = 0; x < reference->cols; ++x)
        for (int c = 0; c < 3; ++c)
          ASSERT_NEAR(ours.rgb[(y * ours.width + x) * 3 + c], reference->at<cv::Vec3f>(y, x)[c], 1e-5)
              << level << " " << x << "," << y;
  }
}

TEST(Pyramid, ComposedKernelEqualsLevelByLevelReduceInside) {
  Frame frame = random_frame(80, 72, 2);
  auto pyramid = build_pyramid(frame, 3);
  for (uint32_t level = 1; level <= 3; ++level) {
    auto k = composed_kernel(level);
    int half = int(k.size() / 2), stride = 1 << level;
    const ImageLevel& target = pyramid[level];
    for (int y = 0; y < int(target.height); ++y) {
      for (int x = 0; x < int(target.width); ++x) {
        int cx = stride * x, cy = stride * y;
        if (cx - half < 0 || cy - half < 0 || cx + half >= 80 || cy + half >= 72) continue;
        double c = 0;
        for (int i = 0; i < int(k.size()); ++i)
          for (int j = 0; j < int(k.size()); ++j)
            c += k[i] * k[j] * pyramid[0].rgb[((cy - half + i) * 80 + cx - half + j) * 3];
        ASSERT_NEAR(c, target.rgb[(y * target.width + x) * 3], 1e-5) << level;
      }
    }
  }
}

TEST(Pyramid, DepthUsesTheLowerMedianOfValidValues) {
  int chosen = -2;
  EXPECT_EQ(median_of_valid({0.0f, 3.0f, 1.0f, 0.0f, 2.0f}, &chosen), 2.0f);
  EXPECT_EQ(chosen, 4);
  EXPECT_EQ(median_of_valid({4.0f, 1.0f, 0.0f, 3.0f}, &chosen), 3.0f);
  EXPECT_EQ(median_of_valid({0.0f, 0.0f}, &chosen), 0.0f);
  EXPECT_EQ(chosen, -1);
}

TEST(Pyramid, SampledPatchesLieInsideAndCarryTheirTargets) {
  Frame frame = random_frame(64, 48, 3);
  auto pyramid = build_pyramid(frame, 2);
  std::mt19937 rng(5);
  PatchBatch batch = sample_patches({&pyramid, &pyramid}, 2, {3, 4}, rng);
  EXPECT_EQ(batch.side, 13u);
  EXPECT_EQ(batch.patch_count(), 7u);
  EXPECT_EQ(batch.patch_ray_count(), 7u * 169u);
  EXPECT_LE(batch.ray_count(), batch.patch_ray_count());
  for (uint32_t r = 0; r < batch.ray_count(); ++r) {
    float u = batch.requests[4 * r], v = batch.requests[4 * r + 1];
    EXPECT_GE(u, 0);
    EXPECT_LT(u, 64);
    EXPECT_GE(v, 0);
    EXPECT_LT(v, 48);
    EXPECT_EQ(batch.requests[4 * r + 3], frame.depth[size_t(v) * 64 + size_t(u)]);
  }
  // The centre ray of each patch sits at 4x the level-2 pixel whose target the patch holds.
  for (uint32_t p = 0; p < batch.patch_count(); ++p) {
    uint32_t centre = batch.ray_of(p * 169 + 84);
    int x = int(batch.requests[4 * centre]) / 4, y = int(batch.requests[4 * centre + 1]) / 4;
    EXPECT_EQ(batch.targets[4 * p], pyramid[2].rgb[(y * pyramid[2].width + x) * 3]);
  }
}

TEST(Pyramid, ABorderKeepsEveryRayAwayFromTheImageEdges) {
  Frame frame = random_frame(64, 48, 3);
  auto pyramid = build_pyramid(frame, 1);
  std::mt19937 rng(8);
  const uint32_t border = 10;
  PatchBatch batch = sample_patches({&pyramid}, 1, {200}, rng, RaySharing::Shared, border);
  float u_min = 1e9f, u_max = -1, v_min = 1e9f, v_max = -1;
  for (uint32_t r = 0; r < batch.ray_count(); ++r) {
    u_min = std::min(u_min, batch.requests[4 * r]);
    u_max = std::max(u_max, batch.requests[4 * r]);
    v_min = std::min(v_min, batch.requests[4 * r + 1]);
    v_max = std::max(v_max, batch.requests[4 * r + 1]);
  }
  EXPECT_GE(u_min, float(border));
  EXPECT_LE(u_max, float(64 - 1 - border));
  EXPECT_GE(v_min, float(border));
  EXPECT_LE(v_max, float(48 - 1 - border));
  // 200 patches of 5x5 on this image reach within a few pixels of the bounds.
  EXPECT_LE(u_min, float(border + 3));
  EXPECT_THROW(sample_patches({&pyramid}, 1, {1}, rng, RaySharing::Shared, 30), std::invalid_argument);
}

uint32_t slot_of(const PatchBatch& batch, uint32_t ray) { return std::bit_cast<uint32_t>(batch.requests[4 * ray + 2]); }

// Many patches on a small image overlap: each distinct (slot, u, v) is one ray, and every
// patch-major position maps to the ray of its own pixel.
TEST(Pyramid, OverlappingPatchesShareTheirRaysWithinASlot) {
  Frame frame = random_frame(40, 32, 4);
  auto pyramid = build_pyramid(frame, 1);
  for (uint32_t level : {0u, 1u}) {
    std::mt19937 rng(6);
    // Lone rays are drawn stratified, so they repeat only once the draws outnumber the pixels.
    const std::vector<uint32_t> per_slot{level == 0 ? 2000u : 60u, 0u, level == 0 ? 1500u : 40u};
    PatchBatch batch = sample_patches({&pyramid, &pyramid, &pyramid}, level, per_slot, rng);
    const uint32_t side = batch.side, per_patch = side * side;
    const int half = int(side / 2);
    ASSERT_EQ(batch.patch_ray_count(), (per_slot[0] + per_slot[2]) * per_patch);
    ASSERT_EQ(batch.patch_rays.size(), batch.patch_ray_count());
    EXPECT_GT(batch.shared_fraction(), 0.15) << "level " << level;
    ASSERT_EQ(batch.slot_ranges.size(), 3u);

    // Slot ranges partition the rays in order; the rays of a range carry its slot and are distinct.
    EXPECT_EQ(batch.slot_ranges[0][0], 0u);
    EXPECT_EQ(batch.slot_ranges[2][1], batch.ray_count());
    for (uint32_t s = 0; s < 3; ++s) {
      if (s > 0) EXPECT_EQ(batch.slot_ranges[s][0], batch.slot_ranges[s - 1][1]);
      std::set<std::pair<float, float>> pixels;
      for (uint32_t r = batch.slot_ranges[s][0]; r < batch.slot_ranges[s][1]; ++r) {
        EXPECT_EQ(slot_of(batch, r), s);
        EXPECT_TRUE(pixels.insert({batch.requests[4 * r], batch.requests[4 * r + 1]}).second) << "ray " << r;
        EXPECT_EQ(batch.requests[4 * r + 3], frame.depth[size_t(batch.requests[4 * r + 1]) * 40 + size_t(batch.requests[4 * r])]);
      }
    }
    EXPECT_EQ(batch.slot_ranges[1][0], batch.slot_ranges[1][1]);  // slot 1 drew no patch
    // Every position of a patch names the ray of its pixel around the patch centre, in the
    // patch's slot; the centre is the target's level-l pixel.
    std::vector<uint32_t> counted(batch.ray_count(), 0u);
    uint32_t valid_positions = 0;
    for (uint32_t p = 0; p < batch.patch_count(); ++p) {
      const uint32_t slot = p < per_slot[0] ? 0u : 2u;
      const uint32_t centre = batch.ray_of(p * per_patch + per_patch / 2);
      const float cu = batch.requests[4 * centre], cv = batch.requests[4 * centre + 1];
      ASSERT_EQ(int(cu) % (1 << level), 0);
      ASSERT_EQ(int(cv) % (1 << level), 0);
      const size_t t = size_t(cv) / (1 << level) * pyramid[level].width + size_t(cu) / (1 << level);
      EXPECT_EQ(batch.targets[4 * p + 1], pyramid[level].rgb[3 * t + 1]);
      for (uint32_t k = 0; k < per_patch; ++k) {
        const uint32_t ray = batch.ray_of(p * per_patch + k);
        ASSERT_LT(ray, batch.ray_count());
        EXPECT_EQ(slot_of(batch, ray), slot);
        EXPECT_EQ(batch.requests[4 * ray], cu + float(int(k % side) - half));
        EXPECT_EQ(batch.requests[4 * ray + 1], cv + float(int(k / side) - half));
        ++counted[ray];
        valid_positions += batch.requests[4 * ray + 3] > 0;
      }
    }
    EXPECT_EQ(batch.ray_multiplicity, counted);
    EXPECT_EQ(ray_multiplicities(batch), counted);
    EXPECT_EQ(batch.valid_depth_rays, valid_positions);

    // Without sharing: the same patches, one ray per position, in patch-major order.
    std::mt19937 again(6);
    PatchBatch duplicated = sample_patches({&pyramid, &pyramid, &pyramid}, level, per_slot, again, RaySharing::Duplicated);
    EXPECT_TRUE(duplicated.patch_rays.empty());
    EXPECT_EQ(duplicated.ray_count(), batch.patch_ray_count());
    EXPECT_EQ(duplicated.targets, batch.targets);
    EXPECT_EQ(duplicated.valid_depth_rays, batch.valid_depth_rays);
    EXPECT_EQ(duplicated.valid_depth_patches, batch.valid_depth_patches);
    for (uint32_t position = 0; position < batch.patch_ray_count(); ++position)
      for (int c = 0; c < 4; ++c)
        ASSERT_EQ(std::bit_cast<uint32_t>(duplicated.requests[4 * position + c]),
                  std::bit_cast<uint32_t>(batch.requests[4 * batch.ray_of(position) + c]));
    const std::array<uint32_t, 2> expected_ranges[3] = {
        {0u, per_slot[0] * per_patch}, {per_slot[0] * per_patch, per_slot[0] * per_patch},
        {per_slot[0] * per_patch, (per_slot[0] + per_slot[2]) * per_patch}};
    for (uint32_t s = 0; s < 3; ++s) EXPECT_EQ(duplicated.slot_ranges[s], expected_ranges[s]);
    EXPECT_EQ(ray_multiplicities(duplicated), std::vector<uint32_t>(duplicated.ray_count(), 1u));
  }
}

TEST(Pyramid, InconsistentSharingIsRejected) {
  Frame frame = random_frame(40, 32, 4);
  auto pyramid = build_pyramid(frame, 1);
  std::mt19937 rng(7);
  PatchBatch batch = sample_patches({&pyramid}, 1, {30}, rng);
  PatchBatch wrong_count = batch;
  ++wrong_count.ray_multiplicity[0];
  EXPECT_THROW(ray_multiplicities(wrong_count), std::invalid_argument);
  PatchBatch out_of_range = batch;
  out_of_range.patch_rays[3] = batch.ray_count();
  out_of_range.ray_multiplicity.clear();
  EXPECT_THROW(ray_multiplicities(out_of_range), std::invalid_argument);
  PatchBatch short_map = batch;
  short_map.patch_rays.pop_back();
  short_map.ray_multiplicity.clear();
  EXPECT_THROW(ray_multiplicities(short_map), std::invalid_argument);
  EXPECT_THROW(sample_patches({&pyramid}, 1, {3, 4}, rng), std::invalid_argument);
}

}  // namespace
}  // namespace slaim::loss
