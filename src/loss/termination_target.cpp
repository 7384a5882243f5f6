#include "slaim/loss/termination_target.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace slaim::loss {

TerminationTarget parse_termination_target(const std::string& name) {
  if (name == "sech2") return TerminationTarget::Sech2;
  if (name == "gaussian") return TerminationTarget::Gaussian;
  if (name == "none") return TerminationTarget::None;
  throw std::invalid_argument("unknown KL target '" + name + "': expected sech2, gaussian or none");
}

const char* to_string(TerminationTarget target) {
  switch (target) {
    case TerminationTarget::Sech2: return "sech2";
    case TerminationTarget::Gaussian: return "gaussian";
    case TerminationTarget::None: return "none";
  }
  return "none";
}

namespace {
double sech2(double y) {
  double c = std::cosh(y);
  return std::isinf(c) ? 0.0 : 1.0 / (c * c);
}

// Composite Simpson on [-10, 10]: the integrands vanish well inside it for S*sigma >= 1.
template <class F>
double integrate(F f) {
  const int n = 200000;
  const double lo = -10.0, hi = 10.0, h = (hi - lo) / n;
  double sum = f(lo) + f(hi);
  for (int i = 1; i < n; ++i) sum += f(lo + i * h) * (i % 2 ? 4.0 : 2.0);
  return sum * h / 3.0;
}
}  // namespace

Sech2Target::Sech2Target(double sharpness, double sigma) : sharpness_(sharpness), sigma_(sigma) {
  if (!(sharpness > 0) || !(sigma > 0))
    throw std::invalid_argument("the sech2 target needs S > 0 and sigma_d > 0");
  double k = sharpness * sigma;
  a_ = integrate([k](double y) { return y * sech2(y) * std::exp(-k * (std::tanh(y) + 1.0)); });
  b_ = integrate([k](double y) { return sech2(y) * std::exp(-k * (std::tanh(y) + 1.0)); });
}

double Sech2Target::shifted_center(double depth) const {
  return (depth - sharpness_ * sigma_ * sigma_ * a_) / (sharpness_ * sigma_ * b_);
}

double Sech2Target::weight(double r, double depth) const {
  double center = shifted_center(depth);
  double y = (r - center) / sigma_;
  if (std::abs(y) > kSupport) return 0.0;
  double exponent = -sharpness_ * sigma_ * (std::tanh(y) - std::tanh(-center / sigma_));
  return sharpness_ * sech2(y) * std::exp(exponent);
}

double gaussian_target_weight(double r, double depth, double sigma) {
  double z = (r - depth) / sigma;
  return std::exp(-0.5 * z * z) / (sigma * std::sqrt(2.0 * std::numbers::pi));
}

}  // namespace slaim::loss
