#include <gtest/gtest.h>

#include <cstdio>
#include <memory>
#include <random>

#include "slaim/field/adam.hpp"
#include "slaim/field/parameter_store.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/render/field_iteration.hpp"
#include "slaim/slam/se3.hpp"
#include "support/gpu_test.hpp"

namespace slaim::render {
namespace {

using slam::exp_so3;

using test::GpuTest;

const field::ParameterGroup kPoses{"poses"};

double rotation_degrees(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180.0 / M_PI;
}

// A field fitted to three frames of the synthetic room from their true poses, shared by the
// tests below (fitting is the slow part).
struct FittedScene {
  io::SyntheticScene scene;
  std::vector<Frame> frames;
  std::vector<std::vector<loss::ImageLevel>> pyramids;
  SceneBox box;
  RenderOptions render;
  loss::LossOptions loss;
  field::ParameterStore store;
  field::Adam adam;
  std::unique_ptr<field::NeuralField> field;
  std::unique_ptr<OccupancyGrid> occupancy;
  std::unique_ptr<Renderer> renderer;
  std::unique_ptr<FieldIteration> iteration;
  static constexpr uint32_t kRays = 1024;
  static constexpr uint32_t kFrames[3] = {0, 10, 20};

  static io::SyntheticSceneOptions scene_options() {
    io::SyntheticSceneOptions o;
    o.width = 128;
    o.height = 96;
    o.frames = 24;
    return o;
  }

  explicit FittedScene(gpu::Context& ctx) : scene(scene_options()), store(ctx), adam(ctx, store) {
    box.minimum = Eigen::Vector3d(-2.2, -1.7, -0.2);
    box.maximum = Eigen::Vector3d(2.2, 1.7, 2.8);
    render.max_samples_per_ray = 48;
    // With lambda_KL = 10 (the paper's TUM value) and this project's per-ray normalisation of
    // the target, colour does not fit here (rgb loss 0.86 after 100 steps, 0.07 with 1).
    loss.lambda_kl = 1;
    field::FieldConfig config;
    config.grid.finest_resolution = static_cast<uint32_t>(box.side() / 0.02);
    field = std::make_unique<field::NeuralField>(ctx, config, store);
    field::add_field_groups(adam, field::AdamSettings{}.learning_rate);
    store.add_group(kPoses, std::vector<float>(6 * 3, 0.0f));
    adam.add_group(kPoses, {1e-3f, 0.9f, 0.99f, 1e-15f, 0.0f, false});
    occupancy = std::make_unique<OccupancyGrid>(ctx, render.grid_resolution);
    renderer = std::make_unique<Renderer>(ctx, render, loss, box, kRays, 3);
    iteration = std::make_unique<FieldIteration>(*renderer, *field);
    for (uint32_t i : kFrames) {
      frames.push_back(scene.render(i));
      pyramids.push_back(loss::build_pyramid(frames.back(), 2));
      occupancy->mark_depth(frames.back(), scene.pose(i), box, 3);
    }
    occupancy->upload();
    fit(ctx);
  }

  void fit(gpu::Context& ctx) {
    for (uint32_t s = 0; s < 3; ++s) renderer->set_base_pose(s, scene.pose(kFrames[s]));
    std::mt19937 rng(1);
    gpu::Recorder recorder(ctx);
    loss::LossValues first, last;
    for (int step = 0; step < 300; ++step) {
      uint32_t per_slot = kRays / 3;
      recorder.begin();
      renderer->set_batch(recorder,
                          loss::sample_patches({&pyramids[0], &pyramids[1], &pyramids[2]}, 0,
                                               {per_slot, per_slot, per_slot}, rng),
                          scene.intrinsics());
      store.record_zero_gradients(recorder);
      iteration->record(recorder, store.parameters(kPoses), *occupancy, field::ParameterGradients::compute,
                        std::nullopt);
      adam.record_step(recorder, field::kFieldGroups);
      recorder.submit_and_wait();
      (step == 0 ? first : last) = renderer->read_losses();
    }
    std::printf("fit: loss %.4f -> %.4f (rgb %.4f depth %.4f kl %.4f)\n", first.total(), last.total(), last.rgb,
                last.depth, last.kl);
  }

  // Gradient descent on slot 0's pose offset from `start`, network frozen; iterations split
  // evenly over pyramid levels `levels`..0. Returns the recovered camera-to-world pose.
  Eigen::Isometry3d track(gpu::Context& ctx, uint32_t frame_slot, const Eigen::Isometry3d& start, uint32_t levels,
                          uint32_t iterations, uint32_t rays) {
    store.upload(kPoses, std::vector<float>(18, 0.0f));
    adam.reset(kPoses);
    renderer->set_base_pose(0, start);
    std::mt19937 rng(7);
    gpu::Recorder recorder(ctx);
    for (uint32_t it = 0; it < iterations; ++it) {
      uint32_t level = levels - std::min(levels, it * (levels + 1) / iterations);
      uint32_t side = loss::receptive_field_side(level);
      // Learning rate falls from 1e-2 to 1e-4 so the last steps can settle to millimetres.
      float fraction = float(it) / float(iterations - 1);
      adam.set_learning_rate(kPoses, 1e-2f * std::pow(1e-2f, fraction));
      recorder.begin();
      renderer->set_batch(recorder, loss::sample_patches({&pyramids[frame_slot]}, level, {rays / (side * side)}, rng),
                          scene.intrinsics());
      store.record_zero_gradients(recorder, kPoses);
      iteration->record(recorder, store.parameters(kPoses), *occupancy, field::ParameterGradients::skip,
                        store.gradients(kPoses));
      adam.record_step(recorder, kPoses);
      recorder.submit_and_wait();
    }
    auto offset = store.download(kPoses);
    Eigen::Isometry3d pose;
    pose.linear() = exp_so3({offset[0], offset[1], offset[2]}) * start.linear();
    pose.translation() = start.translation() + Eigen::Vector3d(offset[3], offset[4], offset[5]);
    return pose;
  }

  static Eigen::Isometry3d perturbed(const Eigen::Isometry3d& truth, const Eigen::Vector3d& rotation_axis,
                                     double degrees, const Eigen::Vector3d& translation) {
    Eigen::Isometry3d p = truth;
    p.linear() = exp_so3(rotation_axis.normalized() * degrees * M_PI / 180.0) * truth.linear();
    p.translation() += translation;
    return p;
  }
};

FittedScene& fitted() {
  static FittedScene scene(test::context());
  return scene;
}

TEST_F(GpuTest, PoseRecoveryFromFiveCentimetresAndThreeDegrees) {
  FittedScene& s = fitted();
  Eigen::Isometry3d truth = s.scene.pose(FittedScene::kFrames[1]);
  Eigen::Isometry3d start =
      FittedScene::perturbed(truth, {0.3, -1.0, 0.5}, 3.0, Eigen::Vector3d(0.03, -0.03, 0.026).normalized() * 0.05);
  Eigen::Isometry3d pose = s.track(ctx(), 1, start, 2, 150, 512);
  double error_mm = (pose.translation() - truth.translation()).norm() * 1000;
  double error_deg = rotation_degrees(pose.linear(), truth.linear());
  std::printf("recovered: %.2f mm, %.3f deg (from 50 mm, 3 deg)\n", error_mm, error_deg);
  EXPECT_LT(error_mm, 2.0);
  EXPECT_LT(error_deg, 0.1);
}

TEST_F(GpuTest, CoarseToFineConvergesFromMoreLargePerturbationsThanLevelZero) {
  FittedScene& s = fitted();
  Eigen::Isometry3d truth = s.scene.pose(FittedScene::kFrames[1]);
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  std::vector<Eigen::Isometry3d> starts;
  for (int i = 0; i < 6; ++i) {
    Eigen::Vector3d axis(normal(rng), normal(rng), normal(rng)), shift(normal(rng), normal(rng), normal(rng));
    starts.push_back(FittedScene::perturbed(truth, axis, 6.0, shift.normalized() * 0.10));
  }
  int converged[3] = {0, 0, 0};
  for (uint32_t levels : {0u, 2u}) {
    for (const auto& start : starts) {
      // The whole budget: at level 2 a patch costs 169 rays, so 1024 rays give 6 loss pixels.
      Eigen::Isometry3d pose = s.track(ctx(), 1, start, levels, 80, FittedScene::kRays);
      double error_cm = (pose.translation() - truth.translation()).norm() * 100;
      double error_deg = rotation_degrees(pose.linear(), truth.linear());
      if (error_cm < 1.0 && error_deg < 0.5) ++converged[levels];
    }
  }
  std::printf("converged from 10 cm / 6 deg: GPL 2 %d of 6, GPL 0 %d of 6\n", converged[2], converged[0]);
  RecordProperty("converged_gpl2", converged[2]);
  RecordProperty("converged_gpl0", converged[0]);
  EXPECT_GE(converged[2], converged[0]);
  EXPECT_GT(converged[2], 0);
}

}  // namespace
}  // namespace slaim::render
