#include "slaim/slam/system.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace slaim::slam {

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

uint32_t pyramid_levels_needed(const SlamOptions& options) {
  if (options.coarse_to_fine != CoarseToFine::pyramid) return 0;
  return std::max(options.tracking.pyramid_level, options.mapping.pyramid_level);
}

// The scene box from the first frame's depth, or an error saying which setting is likely off.
render::SceneBox first_frame_box(const Frame& frame, const Eigen::Isometry3d& pose, const SceneOptions& scene) {
  const size_t valid = static_cast<size_t>(std::count_if(frame.depth.begin(), frame.depth.end(), [](float d) { return d > 0; }));
  const std::string where = frame.depth_path.empty() ? "the first frame" : frame.depth_path;
  if (valid == 0)
    throw std::runtime_error(where + ": no valid depth; the map starts from the first frame's depth (check the depth "
                             "images and dataset.depth_scale, or give scene.box_min and scene.box_max)");
  const render::SceneBox box = scene_box_from_depth(frame, pose, scene.margin);
  if (box.side() > scene.max_box_side) {
    char message[512];
    std::snprintf(message, sizeof(message),
                  ": the scene box from its depth is %.1f m across, more than scene.max_box_side (%.1f m): is "
                  "dataset.depth_scale right (a scale 10 times too small makes depth 10 times too large)? Else lower "
                  "scene.margin (%.2f m), give scene.box_min and scene.box_max, or raise scene.max_box_side",
                  box.side(), scene.max_box_side, scene.margin);
    throw std::runtime_error(where + message);
  }
  return box;
}

double valid_depth_fraction(const Frame& frame) {
  if (frame.depth.empty()) return 0;
  const size_t valid = static_cast<size_t>(std::count_if(frame.depth.begin(), frame.depth.end(), [](float d) { return d > 0; }));
  return double(valid) / double(frame.depth.size());
}

std::string lost_streak_message(const FrameResult& last, const Frame& frame, const TrackingOptions& options) {
  char message[768];
  const std::string where = frame.depth_path.empty() ? "" : " (" + frame.depth_path + ")";
  if (last.lost_reason == LostReason::too_little_depth)
    std::snprintf(message, sizeof(message),
                  "tracking lost for %u frames in a row (tracking.max_lost_frames): the last%s has valid depth on "
                  "%.2f %% of its pixels, under tracking.min_depth_fraction (%.2f %%): check the depth images and "
                  "dataset.depth_scale, or raise tracking.max_lost_frames (0: never stop)",
                  options.max_lost_frames, where.c_str(), 100 * last.valid_depth_fraction, 100 * options.min_depth_fraction);
  else
    std::snprintf(message, sizeof(message),
                  "tracking lost for %u frames in a row (tracking.max_lost_frames): on the last%s tracking did not "
                  "lower the loss (%.6g on the finest level's first rays, %.6g on the same rays at its last iteration): the camera moves faster than "
                  "tracking follows or the view shows too little (more tracking.iterations, a higher "
                  "tracking.pyramid_level), or raise tracking.max_lost_frames (0: never stop)",
                  options.max_lost_frames, where.c_str(), last.same_rays_loss_before, last.same_rays_loss_after);
  return message;
}

}  // namespace

const char* to_string(LostReason reason) {
  switch (reason) {
    case LostReason::none: return "tracking";
    case LostReason::too_little_depth: return "too little depth";
    case LostReason::loss_did_not_fall: return "loss did not fall";
  }
  return "?";
}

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
  result.valid_depth_fraction = valid_depth_fraction(frame);
  std::vector<loss::ImageLevel> pyramid = loss::build_pyramid(frame, pyramid_levels_needed(options_));

  if (!map_) {
    intrinsics_ = intrinsics;
    const Eigen::Isometry3d pose = frame.ground_truth.value_or(Eigen::Isometry3d::Identity());
    render::SceneBox box;
    if (options_.scene.box_min) {
      box.minimum = *options_.scene.box_min;
      box.maximum = *options_.scene.box_max;
    } else {
      box = first_frame_box(frame, pose, options_.scene);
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
  Eigen::Isometry3d pose = initial;
  auto start = std::chrono::steady_clock::now();
  if (result.valid_depth_fraction < options_.tracking.min_depth_fraction) {
    // Nothing to track against, and a keyframe without depth would only thin the map out.
    result.state = TrackingState::lost;
    result.lost_reason = LostReason::too_little_depth;
  } else {
    Tracker::Result tracked = tracker_->track(pyramid, intrinsics, initial);
    result.tracking_seconds = seconds_since(start);
    result.tracking = tracked.losses;
    if (tracked.same_rays) {
      result.same_rays_loss_before = tracked.same_rays->first.total();
      result.same_rays_loss_after = tracked.same_rays->second.total();
    }
    pose = tracked.pose;
    if (!tracked.loss_fell()) {
      result.state = TrackingState::lost;
      result.lost_reason = LostReason::loss_did_not_fall;
    }
  }

  const auto& mapping = options_.mapping;
  const bool usable = result.lost_reason != LostReason::too_little_depth;
  result.keyframe = usable && result.index % mapping.keyframe_interval == 0;
  result.mapped = usable && (result.keyframe || result.index % mapping.interval == 0);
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
  if (result.state == TrackingState::lost) {
    lost_frames_.push_back(result.index);
    ++lost_in_a_row_;
  } else {
    lost_in_a_row_ = 0;
  }
  if (options_.tracking.max_lost_frames && lost_in_a_row_ >= options_.tracking.max_lost_frames)
    throw TrackingLost(lost_streak_message(result, frame, options_.tracking));
  return result;
}

void System::reset() {
  // The tracker and the mapper refer to the map.
  mapper_.reset();
  tracker_.reset();
  map_.reset();
  frames_.clear();
  intrinsics_ = Intrinsics{};
  previous_ = before_previous_ = Eigen::Isometry3d::Identity();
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
