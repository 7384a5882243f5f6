#include "slaim/eval/ate.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

namespace slaim::eval {

ErrorStatistics error_statistics(std::vector<double> errors) {
  ErrorStatistics stats;
  stats.count = errors.size();
  if (errors.empty()) return stats;
  const double n = static_cast<double>(errors.size());
  double sum = 0, sum_squares = 0;
  for (double e : errors) sum += e, sum_squares += e * e;
  stats.mean = sum / n;
  stats.rmse = std::sqrt(sum_squares / n);
  stats.std_dev = std::sqrt(std::max(0.0, sum_squares / n - stats.mean * stats.mean));
  std::sort(errors.begin(), errors.end());
  const size_t middle = errors.size() / 2;
  stats.median = errors.size() % 2 ? errors[middle] : 0.5 * (errors[middle - 1] + errors[middle]);
  stats.min = errors.front();
  stats.max = errors.back();
  return stats;
}

AteResult absolute_trajectory_error(const Trajectory& estimate, const Trajectory& ground_truth,
                                    const AteOptions& options) {
  const auto pairs = associate_by_timestamp(estimate, ground_truth, options.max_time_difference);
  if (pairs.size() < 3)
    throw std::runtime_error("ATE: only " + std::to_string(pairs.size()) + " of " + std::to_string(estimate.size()) +
                             " estimated poses have a ground-truth pose within " +
                             std::to_string(options.max_time_difference) + " s (need 3)");
  Eigen::Matrix3Xd estimated(3, pairs.size()), reference(3, pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) {
    estimated.col(k) = estimate[pairs[k].first].camera_to_world.translation();
    reference.col(k) = ground_truth[pairs[k].second].camera_to_world.translation();
  }
  AteResult result;
  result.alignment = align_points(estimated, reference, options.alignment);
  result.estimate_poses = estimate.size();
  result.ground_truth_poses = ground_truth.size();
  for (size_t k = 0; k < pairs.size(); ++k) {
    result.timestamps.push_back(estimate[pairs[k].first].timestamp);
    result.errors.push_back((result.alignment.apply(Eigen::Vector3d(estimated.col(k))) - reference.col(k)).norm());
  }
  result.translation = error_statistics(result.errors);
  return result;
}

}  // namespace slaim::eval
