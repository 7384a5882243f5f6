#pragma once
// The SLAM system: tracking then mapping for each frame, as a streaming API
// (`process(frame) -> pose`) that a dataset loop or a live camera drives.
#include <memory>
#include <optional>
#include <stdexcept>
#include <vector>

#include "slaim/slam/mapper.hpp"
#include "slaim/slam/tracker.hpp"

namespace slaim::slam {

// Whether a frame was tracked. A frame after the first is lost when its depth is valid on too
// few pixels to track against (TrackingOptions::min_depth_fraction; such a frame is neither
// tracked nor mapped), or when tracking did not lower the loss (Tracker::Result::same_rays: the
// same rays at its last iteration are no better than at the finest level's first).
enum class TrackingState { tracking, lost };
enum class LostReason { none, too_little_depth, loss_did_not_fall };
const char* to_string(LostReason reason);

// Thrown by System::process when TrackingOptions::max_lost_frames frames in a row are lost; the
// frame that reached the limit has been processed (it is in the trajectory).
class TrackingLost : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct FrameResult {
  uint32_t index = 0;  // position in the stream
  double timestamp = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // camera-to-world after tracking and mapping
  bool keyframe = false;
  bool mapped = false;
  double tracking_seconds = 0, mapping_seconds = 0;
  PhaseLosses tracking, local_ba, global_ba;
  TrackingState state = TrackingState::tracking;
  LostReason lost_reason = LostReason::none;
  double valid_depth_fraction = 0;  // of the frame's pixels
  // Tracking's loss on the same rays at the pose it started from and at its end (see
  // Tracker::Result::same_rays); 0 when not compared.
  double same_rays_loss_before = 0, same_rays_loss_after = 0;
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
  // Stream indices of the lost frames, in order, and how many of the latest frames in a row were lost.
  const std::vector<uint32_t>& lost_frames() const { return lost_frames_; }
  uint32_t lost_in_a_row() const { return lost_in_a_row_; }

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
  std::vector<uint32_t> lost_frames_;
  uint32_t lost_in_a_row_ = 0;
};

}  // namespace slaim::slam
