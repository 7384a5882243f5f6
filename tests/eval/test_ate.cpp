#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "slaim/eval/ate.hpp"
#include "slaim/eval/rpe.hpp"
#include "slaim/io/dataset.hpp"
#include "support/gpu_test.hpp"

namespace slaim::eval {
namespace {

namespace fs = std::filesystem;

// A wandering 3-D path sampled at 30 Hz, turning unless `turning` is false.
Trajectory ground_truth_path(size_t count, double t0 = 100.0, bool turning = true) {
  Trajectory trajectory;
  for (size_t i = 0; i < count; ++i) {
    const double t = static_cast<double>(i) / 30.0;
    StampedPose pose;
    pose.timestamp = t0 + t;
    if (turning)
      pose.camera_to_world.linear() = (Eigen::AngleAxisd(0.3 * std::sin(t), Eigen::Vector3d::UnitY()) *
                                       Eigen::AngleAxisd(0.2 * t, Eigen::Vector3d::UnitZ()))
                                          .toRotationMatrix();
    pose.camera_to_world.translation() = Eigen::Vector3d(std::cos(t), 0.5 * std::sin(2 * t), 0.3 * t);
    trajectory.push_back(pose);
  }
  return trajectory;
}

Similarity some_transform(double scale = 1.0) {
  Similarity s;
  s.rotation = (Eigen::AngleAxisd(1.1, Eigen::Vector3d(1, -2, 0.5).normalized())).toRotationMatrix();
  s.translation = Eigen::Vector3d(3.0, -1.0, 0.25);
  s.scale = scale;
  return s;
}

Trajectory transformed(const Trajectory& trajectory, const Similarity& s) {
  Trajectory moved = trajectory;
  for (StampedPose& pose : moved) pose.camera_to_world = s.apply(pose.camera_to_world);
  return moved;
}

TEST(Ate, RigidTransformOfGroundTruthGivesZero) {
  const Trajectory truth = ground_truth_path(120);
  const Similarity motion = some_transform();
  AteResult result = absolute_trajectory_error(transformed(truth, motion), truth);
  EXPECT_EQ(result.translation.count, 120u);
  EXPECT_LT(result.translation.rmse, 1e-9);
  EXPECT_LT(result.translation.max, 1e-9);
  // The alignment found is the inverse of the motion applied.
  EXPECT_TRUE(result.alignment.rotation.isApprox(motion.rotation.transpose(), 1e-9));
  EXPECT_NEAR(result.alignment.scale, 1.0, 1e-15);
}

TEST(Ate, ScaledCopyNeedsSim3) {
  const Trajectory truth = ground_truth_path(120);
  const Trajectory scaled = transformed(truth, some_transform(0.5));
  AteResult rigid = absolute_trajectory_error(scaled, truth);
  EXPECT_GT(rigid.translation.rmse, 0.05);
  AteResult similar = absolute_trajectory_error(scaled, truth, AteOptions{AlignmentKind::sim3});
  EXPECT_LT(similar.translation.rmse, 1e-9);
  EXPECT_NEAR(similar.alignment.scale, 2.0, 1e-9);
}

// Every ground-truth position appears twice (two poses 5 ms apart at one place); the
// estimate moves one copy by +e and the other by -e. The perturbations cancel in the
// centroid and in the cross-covariance, so the best alignment is still the identity and
// the ATE is exactly the size of the perturbations.
TEST(Ate, KnownPerturbationGivesItsRmse) {
  const Trajectory path = ground_truth_path(60);
  Trajectory truth, estimate;
  std::mt19937 random(7);
  std::normal_distribution<double> noise(0.0, 0.02);
  std::vector<double> expected_errors;
  for (const StampedPose& pose : path) {
    const Eigen::Vector3d e(noise(random), noise(random), noise(random));
    for (double sign : {1.0, -1.0}) {
      StampedPose gt = pose;
      gt.timestamp = pose.timestamp + (sign > 0 ? 0.0 : 0.005);
      StampedPose est = gt;
      est.camera_to_world.translation() += sign * e;
      truth.push_back(gt);
      estimate.push_back(est);
      expected_errors.push_back(e.norm());
    }
  }
  const ErrorStatistics expected = error_statistics(expected_errors);
  // A rigid motion of the whole estimate must not change the answer.
  AteResult result = absolute_trajectory_error(transformed(estimate, some_transform()), truth,
                                               AteOptions{AlignmentKind::se3, 0.002});
  EXPECT_EQ(result.translation.count, 120u);
  EXPECT_NEAR(result.translation.rmse, expected.rmse, 1e-9);
  EXPECT_NEAR(result.translation.mean, expected.mean, 1e-9);
  EXPECT_NEAR(result.translation.median, expected.median, 1e-9);
  EXPECT_NEAR(result.translation.max, expected.max, 1e-9);
  EXPECT_GT(expected.rmse, 0.02);  // the check is not vacuous
}

TEST(Ate, AssociatesJitteredTimestampsAndIgnoresUnmatched) {
  const Trajectory truth = ground_truth_path(90);
  Trajectory estimate;
  for (size_t i = 0; i < truth.size(); i += 3) {  // every third pose, stamps off by up to 8 ms
    StampedPose pose = truth[i];
    pose.timestamp += (i % 2 ? 0.008 : -0.006);
    estimate.push_back(pose);
  }
  StampedPose stray = truth.back();
  stray.timestamp += 5.0;  // no ground truth near it
  estimate.push_back(stray);
  AteResult result = absolute_trajectory_error(estimate, truth);
  EXPECT_EQ(result.translation.count, 30u);
  EXPECT_EQ(result.estimate_poses, 31u);
  EXPECT_LT(result.translation.rmse, 1e-9);
  EXPECT_THROW(absolute_trajectory_error(estimate, truth, AteOptions{AlignmentKind::se3, 0.001}), std::runtime_error);
}

TEST(Association, IsOneToOneClosestFirst) {
  Trajectory a(3), b(3);
  a[0].timestamp = 1.00, a[1].timestamp = 1.01, a[2].timestamp = 2.0;
  b[0].timestamp = 1.012, b[1].timestamp = 0.995, b[2].timestamp = 3.0;
  auto pairs = associate_by_timestamp(a, b, 0.02);
  ASSERT_EQ(pairs.size(), 2u);
  // 1.01 <-> 1.012 is the closest pair and goes first; 1.00 then takes 0.995.
  EXPECT_EQ(pairs[0], (std::pair<size_t, size_t>{0, 1}));
  EXPECT_EQ(pairs[1], (std::pair<size_t, size_t>{1, 0}));
}

TEST(Alignment, RecoversAKnownTransformAndIsLeastSquares) {
  std::mt19937 random(3);
  std::uniform_real_distribution<double> uniform(-1, 1);
  Eigen::Matrix3Xd source(3, 40), target(3, 40);
  const Similarity truth = some_transform(1.7);
  for (int i = 0; i < 40; ++i) {
    source.col(i) = Eigen::Vector3d(uniform(random), uniform(random), uniform(random));
    target.col(i) = truth.apply(Eigen::Vector3d(source.col(i)));
  }
  Similarity found = align_points(source, target, AlignmentKind::sim3);
  EXPECT_TRUE(found.rotation.isApprox(truth.rotation, 1e-12));
  EXPECT_TRUE(found.translation.isApprox(truth.translation, 1e-12));
  EXPECT_NEAR(found.scale, 1.7, 1e-12);

  // With noise, no nearby rigid transform does better than the one found.
  for (int i = 0; i < 40; ++i) target.col(i) += 0.05 * Eigen::Vector3d(uniform(random), uniform(random), uniform(random));
  Similarity rigid = align_points(source, target, AlignmentKind::se3);
  auto cost = [&](const Similarity& s) {
    double sum = 0;
    for (int i = 0; i < 40; ++i) sum += (s.apply(Eigen::Vector3d(source.col(i))) - target.col(i)).squaredNorm();
    return sum;
  };
  const double best = cost(rigid);
  for (int axis = 0; axis < 6; ++axis)
    for (double step : {-1e-3, 1e-3}) {
      Similarity nudged = rigid;
      if (axis < 3) nudged.translation(axis) += step;
      else nudged.rotation = Eigen::AngleAxisd(step, Eigen::Vector3d::Unit(axis - 3)) * rigid.rotation;
      EXPECT_GT(cost(nudged), best);
    }
  EXPECT_TRUE(std::abs(rigid.rotation.determinant() - 1.0) < 1e-12);

  Eigen::Matrix3Xd line(3, 5);
  for (int i = 0; i < 5; ++i) line.col(i) = Eigen::Vector3d(i, 2.0 * i, 0);
  EXPECT_THROW(align_points(line, line, AlignmentKind::se3), std::invalid_argument);
  EXPECT_THROW(align_points(source.leftCols(2), target.leftCols(2), AlignmentKind::se3), std::invalid_argument);
}

TEST(Rpe, RigidTransformGivesZeroAndDriftGivesItsRate) {
  const Trajectory truth = ground_truth_path(150);  // 5 s
  RpeResult same = relative_pose_error(transformed(truth, some_transform()), truth);
  EXPECT_EQ(same.translation.count, 150u - 30u);
  EXPECT_LT(same.translation.rmse, 1e-9);
  EXPECT_LT(same.rotation_degrees.rmse, 1e-6);

  // On a path without turns, drift in the camera frame, P_i = G_i T(v t_i) or G_i R(w t_i),
  // makes every 1 s step of the estimate differ from the truth's by exactly v or w.
  const Trajectory straight = ground_truth_path(150, 100.0, false);
  const Eigen::Vector3d velocity(0.03, -0.04, 0.0);  // 5 cm per second
  const double degrees_per_second = 2.0;
  Trajectory drifting = straight;
  for (StampedPose& pose : drifting) {
    const double t = pose.timestamp - straight.front().timestamp;
    Eigen::Isometry3d drift = Eigen::Isometry3d::Identity();
    drift.translation() = velocity * t;
    pose.camera_to_world = pose.camera_to_world * drift;
  }
  RpeResult translated = relative_pose_error(drifting, straight);
  EXPECT_NEAR(translated.translation.rmse, 0.05, 1e-9);
  EXPECT_NEAR(translated.translation.max, 0.05, 1e-9);
  EXPECT_LT(translated.rotation_degrees.max, 1e-6);

  Trajectory turning = straight;
  for (StampedPose& pose : turning) {
    const double t = pose.timestamp - straight.front().timestamp;
    pose.camera_to_world.linear() =
        pose.camera_to_world.linear() *
        Eigen::AngleAxisd(degrees_per_second * t * M_PI / 180.0, Eigen::Vector3d(0, 0.6, 0.8)).toRotationMatrix();
  }
  RpeResult rotated = relative_pose_error(turning, straight);
  EXPECT_NEAR(rotated.rotation_degrees.rmse, 2.0, 1e-6);
  EXPECT_NEAR(rotated.rotation_degrees.min, 2.0, 1e-6);

  RpeResult short_sequence = relative_pose_error(ground_truth_path(20), ground_truth_path(20));
  EXPECT_EQ(short_sequence.translation.count, 0u);
}

TEST(Statistics, MatchHandComputedValues) {
  ErrorStatistics s = error_statistics({3.0, 1.0, 4.0, 2.0});
  EXPECT_EQ(s.count, 4u);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(30.0 / 4.0));
  EXPECT_DOUBLE_EQ(s.max, 4.0);
  EXPECT_DOUBLE_EQ(s.min, 1.0);
  EXPECT_DOUBLE_EQ(error_statistics({5.0, 1.0, 2.0}).median, 2.0);
  EXPECT_EQ(error_statistics({}).count, 0u);
}

TEST(Report, JsonCarriesTheStatistics) {
  const Trajectory truth = ground_truth_path(60);
  AteResult ate = absolute_trajectory_error(truth, truth);
  RpeResult rpe = relative_pose_error(truth, truth);
  auto json = nlohmann::json::parse(trajectory_report_json(ate, &rpe, AlignmentKind::se3));
  EXPECT_EQ(json["ate"]["matched_poses"], 60);
  EXPECT_EQ(json["ate"]["alignment"], "se3");
  EXPECT_DOUBLE_EQ(json["ate"]["translation_m"]["rmse"].get<double>(), ate.translation.rmse);
  EXPECT_EQ(json["rpe"]["translation_m"]["count"], 30);
  EXPECT_EQ(json["ate"]["estimate_to_ground_truth"].size(), 4u);
  EXPECT_FALSE(nlohmann::json::parse(trajectory_report_json(ate, nullptr, AlignmentKind::sim3)).contains("rpe"));
}

// The shared TUM subset's ground truth, associated with its frames the way an estimate would be.
TEST(Ate, SharedTumFramesAssociateWithGroundTruth) {
  const fs::path folder = test::shared_dataset_or_skip("tum_fr1_xyz_150", "groundtruth.txt");
  if (folder.empty()) return;
  io::DatasetOptions options;
  options.type = io::DatasetType::tum;
  options.path = folder;
  auto dataset = io::open_dataset(options);
  const Trajectory frames = *dataset->ground_truth();
  const Trajectory listed = io::read_tum_trajectory(folder / "groundtruth.txt");
  auto pairs = associate_by_timestamp(frames, listed, 0.02);
  EXPECT_EQ(pairs.size(), frames.size());
  // The interpolated frame poses lie within a few millimetres of the nearest mocap samples.
  AteResult result = absolute_trajectory_error(frames, listed);
  EXPECT_EQ(result.translation.count, 150u);
  EXPECT_LT(result.translation.rmse, 0.005);
  EXPECT_GT(result.translation.rmse, 0.0);
}

}  // namespace
}  // namespace slaim::eval
