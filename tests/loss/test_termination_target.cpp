#include <gtest/gtest.h>

#include <cmath>

#include "slaim/loss/termination_target.hpp"

namespace slaim::loss {
namespace {

struct Moments {
  double mass = 0, mean = 0;
};

template <class F>
Moments moments(F weight, double lo, double hi) {
  const int n = 400000;
  double h = (hi - lo) / n, mass = 0, first = 0;
  for (int i = 0; i < n; ++i) {
    double r = lo + (i + 0.5) * h;
    double w = weight(r);
    mass += w * h;
    first += r * w * h;
  }
  return {mass, first / mass};
}

class Sech2Settings : public ::testing::TestWithParam<std::pair<double, double>> {};

TEST_P(Sech2Settings, IntegratesToOneAndItsMeanIsTheDepth) {
  auto [sharpness, sigma] = GetParam();
  Sech2Target target(sharpness, sigma);
  for (double depth : {0.4, 1.3, 3.7}) {
    Moments m = moments([&](double r) { return target.weight(r, depth); }, depth - 12 * sigma, depth + 12 * sigma);
    EXPECT_NEAR(m.mass, 1.0, 1e-3) << "S=" << sharpness << " sigma=" << sigma << " d=" << depth;
    EXPECT_NEAR(m.mean, depth, 1e-3 * sigma) << "S=" << sharpness << " sigma=" << sigma << " d=" << depth;
  }
}

// The paper's settings: TUM, ScanNet, Replica.
INSTANTIATE_TEST_SUITE_P(Paper, Sech2Settings,
                         ::testing::Values(std::make_pair(10000.0, 0.02), std::make_pair(5000.0, 0.04),
                                           std::make_pair(10000.0, 0.01)));

TEST(Sech2Target, HasItsLongTailTowardsTheCamera) {
  // Like the termination of an opaque surface: density rises in front of it and transmittance
  // cuts the distribution off sharply behind, so the mode lies past the mean (the depth).
  Sech2Target target(10000, 0.02);
  double depth = 2.0, best_r = 0, best_w = 0;
  for (double r = 1.8; r < 2.2; r += 1e-5) {
    double w = target.weight(r, depth);
    if (w > best_w) best_w = w, best_r = r;
  }
  EXPECT_GT(best_r, depth);
  EXPECT_GT(target.weight(best_r - 0.02, depth), 10 * target.weight(best_r + 0.02, depth));
  EXPECT_GT(target.shifted_center(depth), depth);
  EXPECT_EQ(target.weight(depth + 11 * 0.02 + 0.1, depth), 0.0);
}

TEST(GaussianTarget, IsANormalDensity) {
  Moments m = moments([](double r) { return gaussian_target_weight(r, 1.5, 0.02); }, 1.0, 2.0);
  EXPECT_NEAR(m.mass, 1.0, 1e-6);
  EXPECT_NEAR(m.mean, 1.5, 1e-9);
}

TEST(TerminationTarget, ParsesNamesAndRejectsOthers) {
  EXPECT_EQ(parse_termination_target("sech2"), TerminationTarget::Sech2);
  EXPECT_EQ(parse_termination_target("gaussian"), TerminationTarget::Gaussian);
  EXPECT_EQ(parse_termination_target("none"), TerminationTarget::None);
  EXPECT_THROW(parse_termination_target("laplace"), std::invalid_argument);
}

}  // namespace
}  // namespace slaim::loss
