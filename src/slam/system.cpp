#include "slaim/slam/system.hpp"

#include <chrono>
#include <stdexcept>

namespace slaim::slam {

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

uint32_t pyramid_levels_needed(const SlamOptions& options) {
  if (options.coarse_to_fine != CoarseToFine::pyramid) return 0;
  return std::max(options.tracking.pyramid_level, options.mapping.pyramid_level);
}

}  // namespace

System::System(gpu::Context& context, const SlamOptions& options) : context_(context), options_(options) {
  options_.validate();
}

System::~System() = default;

FrameResult System::process(const Frame& frame) {
  if (frame.depth.size() != size_t(frame.intrinsics.width) * frame.intrinsics.height ||
      frame.rgb.size() != frame.depth.size() * 3)
    throw std::invalid_argument("frame " + std::to_string(frame.index) + " (" + frame.rgb_path +
                                "): colour and depth do not match its intrinsics");
  FrameResult result;
  result.index = static_cast<uint32_t>(frames_.size());
  result.timestamp = frame.timestamp;
  const Intrinsics& intrinsics = frame.intrinsics;
  std::vector<loss::ImageLevel> pyramid = loss::build_pyramid(frame, pyramid_levels_needed(options_));

  if (!map_) {
    intrinsics_ = intrinsics;
    const Eigen::Isometry3d pose = frame.ground_truth.value_or(Eigen::Isometry3d::Identity());
    render::SceneBox box;
    if (options_.scene.box_min) {
      box.minimum = *options_.scene.box_min;
      box.maximum = *options_.scene.box_max;
    } else {
      box = scene_box_from_depth(frame, pose, options_.scene.margin);
    }
    map_ = std::make_unique<Map>(context_, options_, box);
    tracker_ = std::make_unique<Tracker>(*map_, options_.tracking);
    mapper_ = std::make_unique<Mapper>(*map_, options_.mapping);
    const auto start = std::chrono::steady_clock::now();
    map_->add_keyframe(frame, pose, std::move(pyramid));
    result.global_ba = mapper_->initialise(intrinsics);
    result.mapping_seconds = seconds_since(start);
    result.pose = pose;
    result.keyframe = result.mapped = true;
    frames_.push_back({result.index, frame.timestamp, 0u, 0, Eigen::Isometry3d::Identity()});
    previous_ = before_previous_ = pose;
    return result;
  }

  const Eigen::Isometry3d initial =
      options_.tracking.constant_velocity && frames_.size() >= 2 ? constant_velocity(previous_, before_previous_) : previous_;
  auto start = std::chrono::steady_clock::now();
  Tracker::Result tracked = tracker_->track(pyramid, intrinsics, initial);
  result.tracking_seconds = seconds_since(start);
  result.tracking = tracked.losses;
  Eigen::Isometry3d pose = tracked.pose;

  const auto& mapping = options_.mapping;
  result.keyframe = result.index % mapping.keyframe_interval == 0;
  result.mapped = result.keyframe || result.index % mapping.interval == 0;
  FrameRecord record{result.index, frame.timestamp, std::nullopt, 0, Eigen::Isometry3d::Identity()};
  start = std::chrono::steady_clock::now();
  if (result.keyframe) {
    record.keyframe = static_cast<uint32_t>(map_->keyframes().size());
    map_->add_keyframe(frame, pose, std::move(pyramid));
    Mapper::StepResult step = mapper_->step(intrinsics, nullptr, nullptr);
    result.local_ba = step.local;
    result.global_ba = step.global;
    pose = map_->keyframes()[*record.keyframe].pose;
  } else if (result.mapped) {
    map_->mark_observed(frame, pose);
    Mapper::StepResult step = mapper_->step(intrinsics, &pyramid, &pose);
    result.local_ba = step.local;
    result.global_ba = step.global;
  }
  result.mapping_seconds = seconds_since(start);
  if (!record.keyframe) {
    // The newest keyframe before this frame is the reference of its relative pose.
    record.reference = static_cast<uint32_t>(map_->keyframes().size() - 1);
    record.relative = map_->keyframes()[record.reference].pose.inverse() * pose;
  }
  frames_.push_back(record);
  before_previous_ = previous_;
  previous_ = pose;
  result.pose = pose;
  return result;
}

std::vector<TrajectoryPose> System::trajectory() const {
  std::vector<TrajectoryPose> poses;
  if (!map_) return poses;
  const auto& keyframes = map_->keyframes();
  for (const FrameRecord& f : frames_) {
    TrajectoryPose p;
    p.index = f.index;
    p.timestamp = f.timestamp;
    p.keyframe = f.keyframe.has_value();
    p.pose = f.keyframe ? keyframes[*f.keyframe].pose : orthonormalised(keyframes[f.reference].pose * f.relative);
    poses.push_back(p);
  }
  return poses;
}

}  // namespace slaim::slam
