#include "slaim/eval/rpe.hpp"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

namespace slaim::eval {

RpeResult relative_pose_error(const Trajectory& estimate, const Trajectory& ground_truth, const RpeOptions& options) {
  RpeResult result;
  result.delta_seconds = options.delta_seconds;
  const auto pairs = associate_by_timestamp(estimate, ground_truth, options.max_time_difference);
  if (pairs.size() < 2) return result;
  std::vector<double> times(pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) times[k] = ground_truth[pairs[k].second].timestamp;

  double tolerance = options.delta_tolerance;
  if (tolerance <= 0) {
    std::vector<double> spacing(times.size() - 1);
    for (size_t k = 0; k + 1 < times.size(); ++k) spacing[k] = times[k + 1] - times[k];
    std::nth_element(spacing.begin(), spacing.begin() + spacing.size() / 2, spacing.end());
    tolerance = 0.5 * spacing[spacing.size() / 2];
  }

  std::vector<double> translation_errors, rotation_errors;
  for (size_t a = 0; a < pairs.size(); ++a) {
    const double wanted = times[a] + options.delta_seconds;
    auto after = std::lower_bound(times.begin() + static_cast<std::ptrdiff_t>(a) + 1, times.end(), wanted);
    size_t b = static_cast<size_t>(after - times.begin());
    if (b > a + 1 && (b == times.size() || wanted - times[b - 1] < times[b] - wanted)) --b;
    if (b >= times.size() || b <= a || std::abs(times[b] - wanted) > tolerance) continue;
    const Eigen::Isometry3d& gt_a = ground_truth[pairs[a].second].camera_to_world;
    const Eigen::Isometry3d& gt_b = ground_truth[pairs[b].second].camera_to_world;
    const Eigen::Isometry3d& est_a = estimate[pairs[a].first].camera_to_world;
    const Eigen::Isometry3d& est_b = estimate[pairs[b].first].camera_to_world;
    const Eigen::Isometry3d error = (gt_a.inverse() * gt_b).inverse() * (est_a.inverse() * est_b);
    translation_errors.push_back(error.translation().norm());
    // Angle from the trace, clamped: rounding can push it just past +-1.
    const double cosine = std::clamp((error.rotation().trace() - 1.0) / 2.0, -1.0, 1.0);
    rotation_errors.push_back(std::acos(cosine) * 180.0 / M_PI);
  }
  result.translation = error_statistics(translation_errors);
  result.rotation_degrees = error_statistics(rotation_errors);
  return result;
}

namespace {

nlohmann::json statistics_json(const ErrorStatistics& s) {
  return {{"count", s.count}, {"rmse", s.rmse},     {"mean", s.mean}, {"median", s.median},
          {"std", s.std_dev}, {"min", s.min},       {"max", s.max}};
}

}  // namespace

std::string trajectory_report_json(const AteResult& ate, const RpeResult* rpe, AlignmentKind kind) {
  nlohmann::json matrix = nlohmann::json::array();
  const Eigen::Matrix4d m = ate.alignment.matrix();
  for (int r = 0; r < 4; ++r) matrix.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  nlohmann::json report;
  report["ate"] = {{"alignment", kind == AlignmentKind::sim3 ? "sim3" : "se3"},
                   {"translation_m", statistics_json(ate.translation)},
                   {"estimate_poses", ate.estimate_poses},
                   {"ground_truth_poses", ate.ground_truth_poses},
                   {"matched_poses", ate.errors.size()},
                   {"scale", ate.alignment.scale},
                   {"estimate_to_ground_truth", matrix}};
  if (rpe)
    report["rpe"] = {{"delta_s", rpe->delta_seconds},
                     {"translation_m", statistics_json(rpe->translation)},
                     {"rotation_deg", statistics_json(rpe->rotation_degrees)}};
  return report.dump(2);
}

}  // namespace slaim::eval
