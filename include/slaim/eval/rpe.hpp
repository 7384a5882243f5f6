#pragma once
// Relative pose error: the drift of the estimate's motion over a fixed time step against the
// ground truth's motion over the same step (Sturm et al., IROS 2012). No alignment needed.
#include <string>

#include "slaim/eval/ate.hpp"

namespace slaim::eval {

struct RpeOptions {
  double delta_seconds = 1.0;
  double max_time_difference = 0.02;  // seconds, for pairing estimate and ground truth
  // How far from delta_seconds the second pose of a pair may be; 0: half the median spacing
  // of the matched poses.
  double delta_tolerance = 0.0;
};

struct RpeResult {
  ErrorStatistics translation;       // metres over delta_seconds
  ErrorStatistics rotation_degrees;  // degrees over delta_seconds
  double delta_seconds = 1.0;
};

// Count 0 when the matched poses span less than delta_seconds.
RpeResult relative_pose_error(const Trajectory& estimate, const Trajectory& ground_truth,
                              const RpeOptions& options = {});

// A JSON object with "ate" (and "rpe" when given): statistics in metres and degrees, the
// alignment, and the pose counts.
std::string trajectory_report_json(const AteResult& ate, const RpeResult* rpe, AlignmentKind kind);

}  // namespace slaim::eval
