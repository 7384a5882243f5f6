#pragma once
// Absolute trajectory error: positions of the estimate, aligned onto the ground truth, against
// the ground truth's (Sturm et al., IROS 2012).
#include <string>
#include <vector>

#include "slaim/eval/alignment.hpp"

namespace slaim::eval {

struct ErrorStatistics {
  size_t count = 0;
  double rmse = 0, mean = 0, median = 0, std_dev = 0, min = 0, max = 0;
};
ErrorStatistics error_statistics(std::vector<double> errors);

struct AteOptions {
  AlignmentKind alignment = AlignmentKind::se3;
  double max_time_difference = 0.02;  // seconds, for pairing estimate and ground truth
};

struct AteResult {
  ErrorStatistics translation;  // metres
  Similarity alignment;         // estimate -> ground-truth frame
  size_t estimate_poses = 0, ground_truth_poses = 0;
  std::vector<double> timestamps, errors;  // per matched pose, in the estimate's time order
};

// Throws when fewer than 3 poses match in time.
AteResult absolute_trajectory_error(const Trajectory& estimate, const Trajectory& ground_truth,
                                    const AteOptions& options = {});

}  // namespace slaim::eval
