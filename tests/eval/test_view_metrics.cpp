#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "slaim/eval/view_metrics.hpp"

namespace slaim::eval {
namespace {

// A 2x2 frame whose pixel 1 has no input depth: the rendering there is wrong on purpose, and
// must not count.
const std::vector<float> kInputDepth = {1.0f, 0.0f, 2.0f, 3.0f};
const std::vector<uint8_t> kInputRgb = {255, 0, 0, 0, 0, 0, 0, 0, 0, 51, 51, 51};

TEST(ViewErrors, HandComputedValuesOverValidInputDepth) {
  const std::vector<float> rgb = {0.9f, 0, 0, 1, 1, 1, 0, 0, 0.3f, 0.2f, 0.2f, 0.2f};
  // Pixel 2 has no rendered depth: it is missing, not an error of 2 m.
  const std::vector<float> depth = {1.5f, 7.0f, 0.0f, 2.5f};
  const std::optional<ViewErrors> errors = view_errors(kInputRgb, kInputDepth, rgb, depth);
  ASSERT_TRUE(errors);
  EXPECT_EQ(errors->pixels, 3u);
  // Squared errors 0.1^2 + 0.3^2 = 0.1 over 3 pixels x 3 channels: MSE 1/90, PSNR 10 log10(90).
  EXPECT_NEAR(errors->colour_psnr_db, 10 * std::log10(90.0), 1e-4);
  ASSERT_TRUE(errors->depth_l1_m);
  EXPECT_NEAR(*errors->depth_l1_m, 0.5, 1e-6);
  EXPECT_NEAR(errors->depth_missing_fraction, 1.0 / 3.0, 1e-12);
}

TEST(ViewErrors, ExactMatchIsAFiniteCeiling) {
  std::vector<float> rgb;
  for (uint8_t c : kInputRgb) rgb.push_back(c / 255.0f);
  const std::optional<ViewErrors> errors = view_errors(kInputRgb, kInputDepth, rgb, kInputDepth);
  ASSERT_TRUE(errors);
  EXPECT_GT(errors->colour_psnr_db, 60.0);
  EXPECT_LE(errors->colour_psnr_db, 100.0);
  EXPECT_NEAR(*errors->depth_l1_m, 0.0, 1e-12);
  EXPECT_EQ(errors->depth_missing_fraction, 0.0);
}

TEST(ViewErrors, BlackRenderingWithoutDepth) {
  const std::vector<float> rgb(12, 0.0f), depth(4, 0.0f);
  const std::optional<ViewErrors> errors = view_errors(kInputRgb, kInputDepth, rgb, depth);
  ASSERT_TRUE(errors);
  // Squared errors 1 + 3 x 0.2^2 = 1.12 over 9 values.
  EXPECT_NEAR(errors->colour_psnr_db, -10 * std::log10(1.12 / 9), 1e-4);
  EXPECT_FALSE(errors->depth_l1_m);
  EXPECT_EQ(errors->depth_missing_fraction, 1.0);
}

TEST(ViewErrors, NoneWithoutValidInputDepth) {
  const std::vector<float> rgb(12, 0.5f), depth(4, 1.0f), no_depth(4, 0.0f);
  EXPECT_FALSE(view_errors(kInputRgb, no_depth, rgb, depth));
}

TEST(ViewErrors, SizesMustAgree) {
  const std::vector<float> rgb(9, 0.5f), depth(4, 1.0f);
  EXPECT_THROW(view_errors(kInputRgb, kInputDepth, rgb, depth), std::invalid_argument);
  EXPECT_THROW(view_errors(kInputRgb, kInputDepth, std::vector<float>(12, 0.5f), std::vector<float>(3, 1.0f)),
               std::invalid_argument);
}

TEST(DepthErrorSums, PoolsViews) {
  DepthErrorSums sums;
  sums.add(kInputDepth, std::vector<float>{1.5f, 7.0f, 0.0f, 2.5f});
  sums.add(std::vector<float>{2.0f}, std::vector<float>{1.0f});
  EXPECT_EQ(sums.reference_pixels, 4u);
  EXPECT_EQ(sums.covered_pixels, 3u);
  EXPECT_NEAR(sums.all, 0.5 + 2.0 + 0.5 + 1.0, 1e-6);
  EXPECT_NEAR(sums.covered, 0.5 + 0.5 + 1.0, 1e-6);
  EXPECT_THROW(sums.add(kInputDepth, std::vector<float>(3, 1.0f)), std::invalid_argument);
}

}  // namespace
}  // namespace slaim::eval
