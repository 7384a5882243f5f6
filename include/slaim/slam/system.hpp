#pragma once
// The SLAM system: tracking then mapping for each frame, as a streaming API
// (`process(frame) -> pose`) that a dataset loop or a live camera drives.
#include <memory>
#include <optional>
#include <vector>

#include "slaim/slam/mapper.hpp"
#include "slaim/slam/tracker.hpp"

namespace slaim::slam {

struct FrameResult {
  uint32_t index = 0;  // position in the stream
  double timestamp = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // camera-to-world after tracking and mapping
  bool keyframe = false;
  bool mapped = false;
  double tracking_seconds = 0, mapping_seconds = 0;
  PhaseLosses tracking, local_ba, global_ba;
};

struct TrajectoryPose {
  uint32_t index = 0;
  double timestamp = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  bool keyframe = false;
};

class System {
 public:
  System(gpu::Context& context, const SlamOptions& options);
  ~System();

  // Tracks the frame, maps when the schedule says so, and returns its pose. The first frame
  // fixes the world: its ground-truth pose when it has one, else the identity; the scene box
  // comes from the options or from its depth.
  FrameResult process(const Frame& frame);

  // Drops the map and the trajectory: the next frame starts a new map as the first frame did
  // (its world, its scene box). The context and the pipelines it compiled are kept.
  void reset();

  size_t frames_processed() const { return frames_.size(); }
  // Every processed frame's pose, non-keyframes re-expressed relative to their reference
  // keyframe after BA (pose = keyframe pose * relative pose at the time it was mapped).
  std::vector<TrajectoryPose> trajectory() const;
  // Null until the first frame has been processed.
  Map* map() { return map_.get(); }
  const Map* map() const { return map_.get(); }
  const SlamOptions& options() const { return options_; }
  // The camera of the stream (the first frame's).
  const Intrinsics& intrinsics() const { return intrinsics_; }

 private:
  struct FrameRecord {
    uint32_t index = 0;
    double timestamp = 0;
    std::optional<uint32_t> keyframe;  // its keyframe number when it is one
    uint32_t reference = 0;            // the keyframe its relative pose refers to
    Eigen::Isometry3d relative = Eigen::Isometry3d::Identity();
  };
  gpu::Context& context_;
  SlamOptions options_;
  std::unique_ptr<Map> map_;
  std::unique_ptr<Tracker> tracker_;
  std::unique_ptr<Mapper> mapper_;
  std::vector<FrameRecord> frames_;
  Intrinsics intrinsics_;
  Eigen::Isometry3d previous_ = Eigen::Isometry3d::Identity(), before_previous_ = Eigen::Isometry3d::Identity();
};

}  // namespace slaim::slam
