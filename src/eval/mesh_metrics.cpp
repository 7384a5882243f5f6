#include "slaim/eval/mesh_metrics.hpp"

#include <nanoflann.hpp>
#include <cmath>
#include <stdexcept>
#include <thread>

#include "slaim/eval/mesh_render.hpp"
#include "slaim/eval/view_metrics.hpp"

namespace slaim::eval {
namespace {

struct PointCloudAdaptor {
  const std::vector<Eigen::Vector3f>& points;
  size_t kdtree_get_point_count() const { return points.size(); }
  float kdtree_get_pt(size_t index, size_t dim) const { return points[index][static_cast<Eigen::Index>(dim)]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, PointCloudAdaptor>,
                                                   PointCloudAdaptor, 3, size_t>;

}  // namespace

std::vector<float> nearest_distances(const std::vector<Eigen::Vector3f>& queries,
                                     const std::vector<Eigen::Vector3f>& points) {
  if (points.empty()) throw std::invalid_argument("nearest_distances: no points to search");
  PointCloudAdaptor adaptor{points};
  KdTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  std::vector<float> distances(queries.size());
  auto search = [&](size_t first, size_t last) {
    for (size_t i = first; i < last; ++i) {
      size_t index = 0;
      float squared = 0;
      tree.knnSearch(queries[i].data(), 1, &index, &squared);
      distances[i] = std::sqrt(squared);
    }
  };
  // The machines this runs on are small; two threads halve the time of 200,000 queries.
  const size_t half = queries.size() / 2;
  std::thread second(search, half, queries.size());
  search(0, half);
  second.join();
  return distances;
}

MeshMetrics reconstruction_metrics(const Mesh& reconstruction, const Mesh& ground_truth,
                                   const MeshMetricsOptions& options) {
  validate_mesh(reconstruction);
  validate_mesh(ground_truth);
  if (options.samples == 0) throw std::invalid_argument("mesh metrics need at least one sample");
  if (surface_area(reconstruction) <= 0) throw std::invalid_argument("reconstructed mesh has no surface area");
  if (surface_area(ground_truth) <= 0) throw std::invalid_argument("ground-truth mesh has no surface area");
  const std::vector<Eigen::Vector3f> rec_points = sample_surface(reconstruction, options.samples, options.seed);
  const std::vector<Eigen::Vector3f> gt_points = sample_surface(ground_truth, options.samples, options.seed);
  const std::vector<float> to_gt = nearest_distances(rec_points, gt_points);
  const std::vector<float> to_rec = nearest_distances(gt_points, rec_points);
  MeshMetrics metrics;
  metrics.samples = options.samples;
  double accuracy = 0, completion = 0;
  size_t within = 0;
  for (float d : to_gt) accuracy += d;
  for (float d : to_rec) {
    completion += d;
    within += d < options.completion_threshold;
  }
  metrics.accuracy = accuracy / static_cast<double>(to_gt.size());
  metrics.completion = completion / static_cast<double>(to_rec.size());
  metrics.completion_ratio = static_cast<double>(within) / static_cast<double>(to_rec.size());
  return metrics;
}

DepthL1 depth_l1(const Mesh& reconstruction, const Mesh& ground_truth, const std::vector<Eigen::Isometry3d>& views,
                const Intrinsics& intrinsics) {
  validate_mesh(reconstruction);
  validate_mesh(ground_truth);
  DepthErrorSums sums;
  for (const Eigen::Isometry3d& view : views)
    sums.add(render_depth(ground_truth, intrinsics, view), render_depth(reconstruction, intrinsics, view));
  if (sums.reference_pixels == 0)
    throw std::invalid_argument("depth L1: the ground-truth mesh is not seen from any of the views");
  const double count = static_cast<double>(sums.reference_pixels);
  DepthL1 result;
  result.all = sums.all / count;
  result.covered = sums.covered_pixels ? sums.covered / static_cast<double>(sums.covered_pixels) : 0.0;
  result.missing_fraction = static_cast<double>(sums.reference_pixels - sums.covered_pixels) / count;
  return result;
}

}  // namespace slaim::eval
