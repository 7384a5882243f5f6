#include "slaim/eval/alignment.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <tuple>

namespace slaim::eval {

std::vector<std::pair<size_t, size_t>> associate_by_timestamp(const Trajectory& first, const Trajectory& second,
                                                             double max_difference) {
  std::vector<size_t> order(second.size());
  for (size_t j = 0; j < order.size(); ++j) order[j] = j;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return second[a].timestamp < second[b].timestamp; });
  std::vector<double> sorted_times(order.size());
  for (size_t k = 0; k < order.size(); ++k) sorted_times[k] = second[order[k]].timestamp;

  std::vector<std::tuple<double, size_t, size_t>> candidates;  // (difference, first, second)
  for (size_t i = 0; i < first.size(); ++i) {
    const double t = first[i].timestamp;
    auto begin = std::lower_bound(sorted_times.begin(), sorted_times.end(), t - max_difference);
    for (auto it = begin; it != sorted_times.end() && *it <= t + max_difference; ++it)
      candidates.emplace_back(std::abs(*it - t), i, order[static_cast<size_t>(it - sorted_times.begin())]);
  }
  std::sort(candidates.begin(), candidates.end());
  std::vector<bool> first_used(first.size()), second_used(second.size());
  std::vector<std::pair<size_t, size_t>> pairs;
  for (const auto& [difference, i, j] : candidates) {
    if (first_used[i] || second_used[j]) continue;
    first_used[i] = second_used[j] = true;
    pairs.emplace_back(i, j);
  }
  std::sort(pairs.begin(), pairs.end(), [&](const auto& a, const auto& b) {
    return first[a.first].timestamp < first[b.first].timestamp;
  });
  return pairs;
}

Eigen::Isometry3d Similarity::apply(const Eigen::Isometry3d& pose) const {
  Eigen::Isometry3d moved = Eigen::Isometry3d::Identity();
  moved.linear() = rotation * pose.rotation();
  moved.translation() = apply(Eigen::Vector3d(pose.translation()));
  return moved;
}

Eigen::Matrix4d Similarity::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = scale * rotation;
  m.topRightCorner<3, 1>() = translation;
  return m;
}

namespace {

// Collinear (or coincident) points leave a rotation about their line undetermined.
bool spans_a_plane(const Eigen::Matrix3Xd& points) {
  const Eigen::Matrix3Xd centred = points.colwise() - points.rowwise().mean();
  const Eigen::Vector3d singular = Eigen::JacobiSVD<Eigen::Matrix3d>(centred * centred.transpose()).singularValues();
  return singular(0) > 0 && singular(1) > 1e-12 * singular(0);
}

}  // namespace

Similarity align_points(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, AlignmentKind kind) {
  if (source.cols() != target.cols())
    throw std::invalid_argument("align_points: " + std::to_string(source.cols()) + " source points but " +
                                std::to_string(target.cols()) + " target points");
  if (source.cols() < 3)
    throw std::invalid_argument("alignment needs at least 3 matched positions, got " + std::to_string(source.cols()));
  if (!spans_a_plane(source) || !spans_a_plane(target))
    throw std::invalid_argument("alignment is undetermined: the matched positions lie on one line");
  const Eigen::Matrix4d transform = Eigen::umeyama(source, target, kind == AlignmentKind::sim3);
  Similarity similarity;
  const Eigen::Matrix3d scaled_rotation = transform.topLeftCorner<3, 3>();
  similarity.scale = kind == AlignmentKind::sim3 ? std::cbrt(scaled_rotation.determinant()) : 1.0;
  similarity.rotation = scaled_rotation / similarity.scale;
  similarity.translation = transform.topRightCorner<3, 1>();
  return similarity;
}

}  // namespace slaim::eval
