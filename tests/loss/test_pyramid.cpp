#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>

#include "slaim/loss/pyramid.hpp"

namespace slaim::loss {
namespace {

Frame random_frame(uint32_t width, uint32_t height, uint32_t seed) {
  Frame frame;
  frame.intrinsics.width = width;
  frame.intrinsics.height = height;
  std::mt19937 rng(seed);
  frame.rgb.resize(size_t(width) * height * 3);
  for (auto& c : frame.rgb) c = rng() % 256;
  frame.depth.resize(size_t(width) * height);
  for (auto& d : frame.depth) d = (rng() % 7 == 0) ? 0.0f : 0.5f + (rng() % 1000) * 1e-3f;
  return frame;
}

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
  EXPECT_EQ(batch.ray_count(), 7u * 169u);
  EXPECT_EQ(batch.slot_ranges[0][1], 3u * 169u);
  EXPECT_EQ(batch.slot_ranges[1][1], 7u * 169u);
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
    uint32_t centre = p * 169 + 84;
    int x = int(batch.requests[4 * centre]) / 4, y = int(batch.requests[4 * centre + 1]) / 4;
    EXPECT_EQ(batch.targets[4 * p], pyramid[2].rgb[(y * pyramid[2].width + x) * 3]);
  }
}

}  // namespace
}  // namespace slaim::loss
