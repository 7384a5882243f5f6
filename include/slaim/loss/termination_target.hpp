#pragma once
// Target ray-termination distributions for the KL regulariser (paper Sec. 3.2 and supplement A.1).
#include <cstdint>
#include <string>

namespace slaim::loss {

enum class TerminationTarget { Sech2, Gaussian, None };
TerminationTarget parse_termination_target(const std::string& name);  // "sech2", "gaussian", "none"
const char* to_string(TerminationTarget target);

// The skewed sech^2 target of SLAIM:
//   w(r) = S sech^2((r-d')/s) exp(-S s [tanh((r-d')/s) - tanh(-d'/s)])
// with d' chosen so that the mean of w is the measured depth d. A and B are the integrals
// that give d' and are computed once per (S, s).
class Sech2Target {
 public:
  Sech2Target(double sharpness, double sigma);
  double sharpness() const { return sharpness_; }
  double sigma() const { return sigma_; }
  double integral_a() const { return a_; }
  double integral_b() const { return b_; }
  // d' for a measured depth d (metres).
  double shifted_center(double depth) const;
  // Target density of termination at distance r for measured depth d; zero beyond the
  // support (|r - d'| > kSupport * sigma), as the authors' code does.
  double weight(double r, double depth) const;
  static constexpr double kSupport = 10.0;

 private:
  double sharpness_, sigma_, a_, b_;
};

// DS-NeRF's target: a normal of standard deviation sigma centred on the depth.
double gaussian_target_weight(double r, double depth, double sigma);

}  // namespace slaim::loss
