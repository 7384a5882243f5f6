#pragma once
// The SLAM system: tracking then mapping for each frame, as a streaming API
// (`process(frame) -> pose`) that a dataset loop or a live camera drives; `track(frame)` returns
// after tracking and maps on a worker thread (mapping.asynchronous); `load_map` tracks against
// a saved map without changing it (localisation).
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "slaim/slam/mapper.hpp"
#include "slaim/slam/tracker.hpp"

namespace slaim::slam {

// Whether a frame was tracked. A frame after the first is lost when its depth is valid on too
// few pixels to track against (TrackingOptions::min_depth_fraction; such a frame is neither
// tracked nor mapped), or when tracking made the loss worse (Tracker::Result::same_rays: on the
// same rays, the last iteration's loss is more than TrackingOptions::lost_loss_rise above the
// finest level's first).
enum class TrackingState { tracking, lost };
enum class LostReason { none, too_little_depth, loss_rose };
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
  PoseCorrection tracking_correction;  // how far tracking moved the pose from its prediction
  ReachBoost tracking_reach_boost;     // tracking.reach_margin's factors on the learning rates
  bool tracking_large_correction = false;  // tracked with tracking.large_correction_schedule
};

// A frame whose images are already on the device (a camera upload or a render of the
// application's): buffers of the context's device, used from its queue family, with the layout
// loss::DeviceImages states (each buffer must extend to the next multiple of 4 bytes past its
// image). The submission that reads them waits for `ready`; when it returns they may change.
struct DeviceFrame {
  uint32_t index = 0;
  double timestamp = 0.0;
  Intrinsics intrinsics;  // width and height are the images'
  VkBuffer colour = VK_NULL_HANDLE;
  VkDeviceSize colour_offset = 0;
  loss::ColourLayout colour_layout = loss::ColourLayout::rgba8;
  uint32_t colour_row_pitch = 0;  // bytes; 0: tightly packed
  VkBuffer depth = VK_NULL_HANDLE;
  VkDeviceSize depth_offset = 0;
  loss::DepthLayout depth_layout = loss::DepthLayout::float32_metres;
  uint32_t depth_row_pitch = 0;
  float depth_scale = 1.0f;  // metres per unit of uint16 depth
  std::vector<gpu::SemaphoreWait> ready;
  std::optional<Eigen::Isometry3d> ground_truth;
  std::string name;  // for messages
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
  // comes from the options or from its depth. With SlamOptions::poses ground_truth every frame
  // is placed at its ground-truth pose instead of tracked (std::runtime_error for a frame
  // without one) and mapping keeps the poses as placed.
  // Waits for any asynchronous mapping still queued first (and rethrows its error).
  FrameResult process(const Frame& frame);
  // The same for a frame on the device: its pyramid is built there and tracking reads only
  // the device; its level-0 images come to the host only when the frame is mapped (the
  // occupancy grid is marked from its depth on the host).
  FrameResult process(const DeviceFrame& frame);

  // With mapping.asynchronous: tracks the frame and returns its pose as tracked; the frame's
  // mapping (a keyframe, a mapping step) is queued for the worker thread, which runs it while
  // the caller tracks the next frames. Tracking and mapping share the map's device resources
  // and take turns a phase at a time: tracking waits at most for the mapping phase in flight.
  // When mapping lags:
  //  - keyframes are chosen as process() chooses them (every mapping.keyframe_interval-th
  //    usable frame); a keyframe joins the map when the worker reaches it, so the frames
  //    tracked meanwhile are tracked against the map without it;
  //  - constant velocity extrapolates the last two poses as tracked (process() uses them as
  //    mapping refined them); BA's refinements reach trajectory() when a frame's mapping ends;
  //  - more than mapping.queue_length frames waiting to be mapped make track() wait for the
  //    worker before it tracks (backpressure).
  // An error of the worker is rethrown by the next track(), process() or wait_until_mapped()
  // (and by every later one, until reset()). The first frame starts the map here, before
  // track() returns. Without mapping.asynchronous, track() is process().
  FrameResult track(const Frame& frame);
  FrameResult track(const DeviceFrame& frame);
  // Blocks until the worker has mapped every queued frame; rethrows its error.
  void wait_until_mapped();
  // The results of frames whose asynchronous mapping ended since the last call, in order:
  // pose after mapping, keyframe, mapped, mapping_seconds (time the mapping held the map) and
  // the BA losses; the tracking fields as track() returned them.
  std::vector<FrameResult> take_mapped_results();
  // Frames tracked whose mapping has not ended.
  size_t frames_awaiting_mapping() const;

  // One more global BA over every keyframe of this system's map (mapping.global_iterations,
  // its schedule and pose learning rates; keyframe 0 fixed), for the end of a stream: the frames
  // that are not keyframes follow their reference keyframes in trajectory(). Waits for any
  // asynchronous mapping first. Throws std::logic_error without a map of its own (none yet, or
  // a loaded one, which localisation keeps frozen).
  PhaseLosses refine_map();

  // Localisation (with SlamOptions::poses tracked only; std::invalid_argument otherwise): the
  // following frames are tracked against `map` (as io::load_checkpoint
  // restores it), which stays frozen: no keyframes, no mapping, no occupancy changes. The
  // first frame is placed at its ground-truth pose when it has one, else at the identity (the
  // map's world); later ones are tracked from the constant-velocity prediction and lost as in
  // a normal run. Drops this system's own map and trajectory first. Throws
  // std::invalid_argument naming the first setting in which the map's options and this
  // system's differ in a way that changes rendering (see localisation_options), or when this
  // system's tracking rays exceed what the map's renderer holds.
  void load_map(std::unique_ptr<Map> map);
  bool localising() const { return localising_; }

  // Drops the trajectory and the tracking state, and the map unless it was loaded (load_map):
  // the next frame starts a new map as the first frame did (its world, its scene box), or is
  // placed as a localisation's first frame. Queued asynchronous mapping is dropped; the frame
  // the worker is mapping is finished first. The context and the pipelines it compiled are kept.
  void reset();

  // Frames tracked so far (with asynchronous mapping, some may still await their mapping).
  size_t frames_processed() const { return frames_.size(); }
  // Every processed frame's pose, non-keyframes re-expressed relative to their reference
  // keyframe after BA (pose = keyframe pose * relative pose at the time it was mapped); a frame
  // still awaiting asynchronous mapping and a localised frame at the pose tracking gave it.
  // Waits for the mapping phase in flight.
  std::vector<TrajectoryPose> trajectory() const;
  // Null until the first frame has been processed (or a map loaded). While frames await
  // asynchronous mapping the worker uses the map: call wait_until_mapped() before using it.
  Map* map() { return map_.get(); }
  const Map* map() const { return map_.get(); }
  const SlamOptions& options() const { return options_; }
  // Per-kernel device times (GPU timestamps) of every submission from now on, summed per
  // section: "tracking", "local BA", "global BA", "frame pyramid", ... (see
  // gpu::Recorder::section_profiles). A timestamp follows every command while it is on. A map
  // made later (the first frame's, a loaded one) is profiled too, its sums starting from zero.
  void set_kernel_profiling(bool enabled);
  bool kernel_profiles_enabled() const { return kernel_profiling_; }
  // The sections of the map's recorder, then the frame recorder's.
  std::vector<gpu::Recorder::SectionProfile> kernel_profiles() const;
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
    // The keyframe its relative pose refers to; none: `relative` is the world pose (a frame
    // awaiting its mapping, or a localised one).
    std::optional<uint32_t> reference;
    Eigen::Isometry3d relative = Eigen::Isometry3d::Identity();
  };
  struct Worker;
  struct MappingWork;
  class TurnLock;
  class Turn;

  struct StagedFrame;

  // Checks the frame and sizes frame_pyramid_ for it; returns the build of its pyramid, which
  // the tracking phase records into its own submission (a device frame's `ready` semaphores
  // with it), or build_frame_pyramid() runs for a frame that is not tracked.
  PhasePrologue stage_host_frame(const Frame& frame);
  PhasePrologue stage_device_frame(const DeviceFrame& frame);
  void prepare_frame_pyramid(const Intrinsics& intrinsics);
  // Runs a staged build in a submission of its own.
  void build_frame_pyramid(const PhasePrologue& build);
  // The share of the built frame's pixels with valid depth.
  double valid_depth_fraction(const Intrinsics& intrinsics) const;
  // Sets the result's depth fraction; below tracking.min_depth_fraction marks the frame lost
  // for too little depth and returns false.
  bool count_depth(const Intrinsics& intrinsics, FrameResult& result) const;
  // A device copy of the staged frame's pyramid, for mapping to draw from after the next frame
  // is staged; a device frame's level-0 images also become its host images (the occupancy
  // grid is marked from them on the host).
  std::unique_ptr<loss::DevicePyramid> keep_images(StagedFrame& staged);
  // A device frame's level-0 images as its host images, once (keep_images does it too).
  void fetch_host_images(StagedFrame& staged);
  // `frame`, or its copy in `moved` with the depth moved to the colour image's time where
  // SlamOptions::align_depth_to_colour_time asks for it and two poses give the motion.
  const Frame& at_colour_time(const Frame& frame, Frame& moved) const;
  // process() and track() after staging.
  FrameResult process_staged(StagedFrame& staged, const PhasePrologue& build);
  // track_staged stages the frame itself (host: staged.caller; device: device_frame).
  FrameResult track_staged(StagedFrame& staged, const DeviceFrame* device_frame = nullptr);
  // The staged frame's result: index and timestamp.
  FrameResult begin_frame(const Frame& frame) const;
  // The first frame of a new map: box, map, tracker, mapper and the initial mapping.
  void start_map(const Frame& frame, std::unique_ptr<loss::DevicePyramid> pyramid, FrameResult& result);
  // Tracks a frame after the first from the motion model against frame_pyramid_, which
  // `build` builds in the same submission; sets the result's tracking fields and depth fraction.
  // With poses: ground_truth, place_at_ground_truth instead.
  Eigen::Isometry3d track_frame(const Frame& frame, FrameResult& result, const PhasePrologue& build);
  // The frame's ground-truth pose (an error without one), its pyramid built and its depth
  // fraction counted; nothing is tracked.
  Eigen::Isometry3d place_at_ground_truth(const Frame& frame, FrameResult& result, const PhasePrologue& build);
  // Chooses whether the frame, tracked to `pose`, becomes a keyframe and is mapped.
  void schedule_mapping(FrameResult& result, const Eigen::Isometry3d& pose);
  // Maps a tracked frame as scheduled and completes its record; `pose` becomes the pose after
  // mapping. `pyramid` is its kept copy; null for a frame that is no keyframe and is mapped
  // before the next is staged, from frame_pyramid_.
  void map_frame(const Frame& frame, std::unique_ptr<loss::DevicePyramid> pyramid, Eigen::Isometry3d& pose,
                 FrameResult& result, FrameRecord& record);
  // The motion model and the lost-frame count after a frame; throws TrackingLost at the limit.
  void end_frame(const FrameResult& result, const Eigen::Isometry3d& pose, const Frame& frame);
  // The placement of a localisation's first frame.
  void place_first_localised_frame(const Frame& frame, FrameResult& result);
  // Forgets the frames: trajectory, motion model, lost frames.
  void clear_stream();
  // Rethrows the worker's error, if any.
  void rethrow_mapping_error() const;
  // Drops queued work and stops the worker after the frame it is mapping.
  void stop_worker();
  void run_worker();

  gpu::Context& context_;
  SlamOptions options_;
  // Tracking (and trajectory()) before mapping: held by whoever uses the map's device
  // resources, frames_ or the keyframes while the worker may run.
  std::unique_ptr<TurnLock> turns_;
  // The current frame's pyramid on the device, and the recorder that builds it.
  std::unique_ptr<loss::DevicePyramid> frame_pyramid_;
  std::unique_ptr<gpu::Recorder> frame_recorder_;
  bool kernel_profiling_ = false;
  std::unique_ptr<Map> map_;
  std::unique_ptr<Tracker> tracker_;
  std::unique_ptr<Mapper> mapper_;
  std::vector<FrameRecord> frames_;
  Intrinsics intrinsics_;
  // The last frames' colour times and poses, oldest first. The last two give tracking's
  // constant-velocity guess; all of them the motion at_colour_time moves depth by, averaged
  // over a few frames so that one frame's pose noise barely reaches it (moved by the last step
  // alone, every pose's noise fed the next frame's depth, and fr1/xyz tracked to 1.90 against
  // 1.79 cm).
  std::deque<std::pair<double, Eigen::Isometry3d>> recent_poses_;
  // The last tracked frame's, which the next phase should reach; none before the first.
  std::optional<PoseCorrection> previous_correction_;
  Eigen::Isometry3d last_mapped_pose_ = Eigen::Isometry3d::Identity();  // as tracked
  std::vector<uint32_t> lost_frames_;
  uint32_t lost_in_a_row_ = 0;
  bool localising_ = false;
  std::unique_ptr<Worker> worker_;  // started by the first asynchronous track()
};

}  // namespace slaim::slam
