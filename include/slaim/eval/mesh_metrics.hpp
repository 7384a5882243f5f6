#pragma once
// Reconstruction metrics of the Co-SLAM / NICE-SLAM protocol, in metres.
#include <Eigen/Geometry>
#include <optional>
#include <vector>

#include "slaim/eval/mesh.hpp"
#include "slaim/frame.hpp"

namespace slaim::eval {

struct MeshMetricsOptions {
  size_t samples = 200000;            // points sampled uniformly by area on each mesh
  uint64_t seed = 0;
  double completion_threshold = 0.05; // metres
};

struct MeshMetrics {
  double accuracy = 0;          // mean distance from reconstruction samples to the nearest GT sample
  double completion = 0;        // mean distance from GT samples to the nearest reconstruction sample
  double completion_ratio = 0;  // share of GT samples within completion_threshold of the reconstruction
  size_t samples = 0;
  size_t depth_views = 0;
};

struct DepthL1 {
  double all = 0;               // mean over the pixels the ground truth covers; holes count with depth 0
  double covered = 0;           // mean over the pixels both meshes cover (0 when none)
  double missing_fraction = 0;  // share of ground-truth pixels the reconstruction leaves empty
};

// For every query, the distance to the nearest of `points` (k-d tree).
std::vector<float> nearest_distances(const std::vector<Eigen::Vector3f>& queries,
                                     const std::vector<Eigen::Vector3f>& points);

// Accuracy, completion and completion ratio; throws std::invalid_argument for a mesh without area.
MeshMetrics reconstruction_metrics(const Mesh& reconstruction, const Mesh& ground_truth,
                                   const MeshMetricsOptions& options = {});

// Mean |depth_rec - depth_gt| over the pixels where the ground truth rendered depth, both meshes
// rendered at every view. `all` counts a pixel the reconstruction leaves empty with depth 0, as
// the NICE-SLAM protocol does, so holes dominate it; `covered` and `missing_fraction` separate
// the surface error from the holes. Throws std::invalid_argument when the ground truth covers no
// pixel in any view.
DepthL1 depth_l1(const Mesh& reconstruction, const Mesh& ground_truth, const std::vector<Eigen::Isometry3d>& views,
                const Intrinsics& intrinsics);

}  // namespace slaim::eval
