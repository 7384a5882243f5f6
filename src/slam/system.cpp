#include "slaim/slam/system.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

#include "slaim/slam/depth_time.hpp"
#include "slaim/slam/schedule.hpp"

namespace slaim::slam {

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

uint32_t pyramid_levels_needed(const SlamOptions& options) {
  if (options.coarse_to_fine != CoarseToFine::pyramid) return 0;
  return std::max(options.tracking.pyramid_level, options.mapping.pyramid_level);
}

// The frame's ground-truth pose, which `poses: ground_truth` places it at.
Eigen::Isometry3d required_ground_truth(const Frame& frame) {
  if (!frame.ground_truth) {
    const std::string where = frame.depth_path.empty() ? "" : " (" + frame.depth_path + ")";
    throw std::runtime_error("frame " + std::to_string(frame.index) + where +
                             " has no ground-truth pose; poses: ground_truth needs one for every frame (or poses: tracked)");
  }
  return *frame.ground_truth;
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
                  "tracking lost for %u frames in a row (tracking.max_lost_frames): on the last%s tracking made "
                  "the loss worse (%.6g on the finest level's first rays, %.6g on the same rays at its last iteration, "
                  "more than tracking.lost_loss_rise = %.0f %% above): the camera moves faster than tracking follows, "
                  "the view shows too little or the learning rates are too high (more tracking.iterations, a higher "
                  "tracking.pyramid_level, lower tracking learning rates), or raise tracking.max_lost_frames (0: never stop)",
                  options.max_lost_frames, where.c_str(), last.same_rays_loss_before, last.same_rays_loss_after,
                  100 * options.lost_loss_rise);
  return message;
}

}  // namespace

const char* to_string(LostReason reason) {
  switch (reason) {
    case LostReason::none: return "tracking";
    case LostReason::too_little_depth: return "too little depth";
    case LostReason::loss_rose: return "loss rose";
  }
  return "?";
}

// Turns on the map's device resources (renderer, recorder, parameter store, rng) and on the
// state tracking and mapping share (frames_, the keyframes): one holder at a time, and a
// tracker waiting is served before the worker's next phase.
class System::TurnLock {
 public:
  void lock_tracking() {
    std::unique_lock lock(mutex_);
    ++tracking_waiting_;
    changed_.wait(lock, [&] { return !held_; });
    --tracking_waiting_;
    held_ = true;
  }
  void lock_mapping() {
    std::unique_lock lock(mutex_);
    changed_.wait(lock, [&] { return !held_ && tracking_waiting_ == 0; });
    held_ = true;
  }
  void unlock() {
    {
      std::lock_guard lock(mutex_);
      held_ = false;
    }
    changed_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable changed_;
  bool held_ = false;
  uint32_t tracking_waiting_ = 0;
};

// A turn held for a scope. A mapping turn is given up and taken again between the phases of a
// step (yield), and counts the seconds it was held.
class System::Turn {
 public:
  Turn(TurnLock& lock, bool tracking) : lock_(lock), tracking_(tracking) { take(); }
  ~Turn() { release(); }
  Turn(const Turn&) = delete;
  Turn& operator=(const Turn&) = delete;
  void yield() {
    release();
    take();
  }
  double held_seconds() const { return held_ + (holding_ ? seconds_since(since_) : 0.0); }

 private:
  void take() {
    tracking_ ? lock_.lock_tracking() : lock_.lock_mapping();
    holding_ = true;
    since_ = std::chrono::steady_clock::now();
  }
  void release() {
    if (!holding_) return;
    held_ += seconds_since(since_);
    holding_ = false;
    lock_.unlock();
  }
  TurnLock& lock_;
  bool tracking_;
  bool holding_ = false;
  double held_ = 0;
  std::chrono::steady_clock::time_point since_;
};

// A tracked frame waiting for the worker: its images when it is to be mapped.
struct System::MappingWork {
  FrameResult result;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // as tracked
  Frame frame;
  std::unique_ptr<loss::DevicePyramid> pyramid;
};

struct System::Worker {
  std::mutex mutex;
  std::condition_variable changed;  // the queue, busy, stop or error changed
  std::deque<MappingWork> queue;
  size_t queued_mapping = 0;  // frames of the queue to be mapped (the others only complete their record)
  bool busy = false, stop = false;
  std::vector<FrameResult> finished;
  std::exception_ptr error;
  uint32_t error_frame = 0;
  std::thread thread;
};

System::System(gpu::Context& context, const SlamOptions& options)
    : context_(context), options_(options), turns_(std::make_unique<TurnLock>()) {
  options_.validate();
}

System::~System() { stop_worker(); }

// A frame between staging and the end of its processing: its pyramid is in frame_pyramid_.
namespace {
// A device frame's metadata as a host frame carries it, without images.
Frame metadata_of(const DeviceFrame& frame) {
  return {frame.index, frame.timestamp, frame.intrinsics, {}, {}, frame.ground_truth, frame.name, frame.name};
}
}  // namespace

struct System::StagedFrame {
  const Frame* caller = nullptr;  // a host frame: the caller's, images included
  Frame fetched;                  // a device frame: its metadata, and its images once fetched
  const Frame& frame() const { return caller ? *caller : fetched; }
};

PhasePrologue System::stage_host_frame(const Frame& frame) {
  if (frame.depth.size() != size_t(frame.intrinsics.width) * frame.intrinsics.height ||
      frame.rgb.size() != frame.depth.size() * 3)
    throw std::invalid_argument("frame " + std::to_string(frame.index) + " (" + frame.rgb_path +
                                "): colour and depth do not match its intrinsics");
  prepare_frame_pyramid(frame.intrinsics);
  return {[this, &frame](gpu::Recorder& recorder) { frame_pyramid_->record_build(recorder, frame); }, {}};
}

PhasePrologue System::stage_device_frame(const DeviceFrame& frame) {
  const std::string name = frame.name.empty() ? "device frame " + std::to_string(frame.index) : frame.name;
  const Intrinsics& k = frame.intrinsics;
  if (k.width == 0 || k.height == 0 || !(k.fx > 0) || !(k.fy > 0))
    throw std::invalid_argument(name + ": intrinsics need a width, a height and positive focal lengths");
  // The images' buffers as far as slaim reads them: to the word after each image. They stay
  // adopted until the build is recorded, which may be later, into the tracking phase.
  auto end_of = [&](VkDeviceSize offset, uint32_t pitch, uint32_t pixel_bytes) {
    return (offset + loss::image_bytes(k.width, k.height, pitch, pixel_bytes) + 3) / 4 * 4;
  };
  const VkDeviceSize colour_end =
      end_of(frame.colour_offset, frame.colour_row_pitch, loss::bytes_per_pixel(frame.colour_layout));
  const VkDeviceSize depth_end = end_of(frame.depth_offset, frame.depth_row_pitch, loss::bytes_per_pixel(frame.depth_layout));
  struct Adopted {
    gpu::Buffer colour, depth;
    loss::DeviceImages images;
  };
  auto adopted = std::make_shared<Adopted>(Adopted{gpu::Buffer::adopted(context_, frame.colour, colour_end, name + " colour"),
                                                   gpu::Buffer::adopted(context_, frame.depth, depth_end, name + " depth"),
                                                   {}});
  loss::DeviceImages& images = adopted->images;
  images.colour = adopted->colour.range(frame.colour_offset);
  images.colour_layout = frame.colour_layout;
  images.colour_row_pitch = frame.colour_row_pitch;
  images.depth = adopted->depth.range(frame.depth_offset);
  images.depth_layout = frame.depth_layout;
  images.depth_row_pitch = frame.depth_row_pitch;
  images.depth_scale = frame.depth_scale;
  try {
    prepare_frame_pyramid(k);
    frame_pyramid_->check_build(images);
  } catch (const std::invalid_argument& error) {
    throw std::invalid_argument(name + ": " + error.what());
  }
  return {[this, adopted](gpu::Recorder& recorder) { frame_pyramid_->record_build(recorder, adopted->images); }, frame.ready};
}

void System::prepare_frame_pyramid(const Intrinsics& intrinsics) {
  if (!frames_.empty() && (intrinsics.width != intrinsics_.width || intrinsics.height != intrinsics_.height))
    throw std::invalid_argument("frame of " + std::to_string(intrinsics.width) + "x" + std::to_string(intrinsics.height) +
                                " pixels in a stream of " + std::to_string(intrinsics_.width) + "x" +
                                std::to_string(intrinsics_.height));
  if (!frame_pyramid_ || frame_pyramid_->width() != intrinsics.width || frame_pyramid_->height() != intrinsics.height)
    frame_pyramid_ = std::make_unique<loss::DevicePyramid>(context_, intrinsics.width, intrinsics.height,
                                                           pyramid_levels_needed(options_));
  if (!frame_recorder_) {
    frame_recorder_ = std::make_unique<gpu::Recorder>(context_);
    frame_recorder_->set_profiling(kernel_profiling_);
  }
}

void System::build_frame_pyramid(const PhasePrologue& build) {
  frame_recorder_->set_profile_section("frame pyramid");
  frame_recorder_->begin();
  build.record(*frame_recorder_);
  frame_recorder_->end();
  gpu::SubmitInfo submit;
  submit.wait = build.wait;
  frame_recorder_->submit(submit);
  frame_recorder_->wait();
}

std::unique_ptr<loss::DevicePyramid> System::keep_images(StagedFrame& staged) {
  auto kept = std::make_unique<loss::DevicePyramid>(context_, frame_pyramid_->width(), frame_pyramid_->height(),
                                                    frame_pyramid_->max_level());
  frame_recorder_->set_profile_section("keyframe copy");
  frame_recorder_->begin();
  kept->record_copy(*frame_recorder_, *frame_pyramid_);
  frame_recorder_->submit_and_wait();
  fetch_host_images(staged);
  return kept;
}

void System::fetch_host_images(StagedFrame& staged) {
  if (!staged.caller && staged.fetched.depth.empty()) {
    // The device decoded 8-bit colour as byte / 255, which rounds back to the byte exactly.
    const loss::ImageLevel level0 = frame_pyramid_->download_level(0);
    staged.fetched.rgb.resize(level0.rgb.size());
    for (size_t i = 0; i < level0.rgb.size(); ++i)
      staged.fetched.rgb[i] = static_cast<uint8_t>(std::lround(std::clamp(level0.rgb[i], 0.0f, 1.0f) * 255.0f));
    staged.fetched.depth = level0.depth;
  }
}

namespace {
// Frames whose poses give the motion that depth is moved by (at least the two of the
// constant-velocity guess).
constexpr size_t kDepthMotionPoses = 5;
}  // namespace

const Frame& System::at_colour_time(const Frame& frame, Frame& moved) const {
  if (!options_.align_depth_to_colour_time || frame.depth_time_offset == 0 || recent_poses_.size() < 2) return frame;
  const auto& [oldest_time, oldest_pose] = recent_poses_.front();
  const auto& [newest_time, newest_pose] = recent_poses_.back();
  if (!(newest_time > oldest_time)) return frame;
  moved = frame;
  moved.depth = depth_at_colour_time(frame, oldest_pose, oldest_time, newest_pose, newest_time);
  return moved;
}

FrameResult System::begin_frame(const Frame& frame) const {
  FrameResult result;
  result.index = static_cast<uint32_t>(frames_.size());
  result.timestamp = frame.timestamp;
  return result;
}

double System::valid_depth_fraction(const Intrinsics& intrinsics) const {
  const double pixels = double(intrinsics.width) * intrinsics.height;
  return pixels > 0 ? frame_pyramid_->valid_depth_pixels() / pixels : 0.0;
}

void System::start_map(const Frame& frame, std::unique_ptr<loss::DevicePyramid> pyramid, FrameResult& result) {
  intrinsics_ = frame.intrinsics;
  const Eigen::Isometry3d pose = options_.poses == PoseSource::ground_truth
                                     ? required_ground_truth(frame)
                                     : frame.ground_truth.value_or(Eigen::Isometry3d::Identity());
  render::SceneBox box;
  if (options_.scene.box_min) {
    box.minimum = *options_.scene.box_min;
    box.maximum = *options_.scene.box_max;
  } else {
    box = first_frame_box(frame, pose, options_.scene);
  }
  map_ = std::make_unique<Map>(context_, options_, box);
  map_->recorder().set_profiling(kernel_profiling_);
  tracker_ = std::make_unique<Tracker>(*map_, options_.tracking);
  mapper_ = std::make_unique<Mapper>(*map_, options_.mapping);
  const auto start = std::chrono::steady_clock::now();
  map_->add_keyframe(frame, pose, std::move(pyramid));
  result.global_ba = mapper_->initialise(frame.intrinsics);
  result.mapping_seconds = seconds_since(start);
  result.pose = pose;
  result.keyframe = result.mapped = true;
  frames_.push_back({result.index, frame.timestamp, 0u, std::nullopt, Eigen::Isometry3d::Identity()});
  last_mapped_pose_ = pose;
  recent_poses_.assign(1, {frame.timestamp, pose});
}

void System::place_first_localised_frame(const Frame& frame, FrameResult& result) {
  intrinsics_ = frame.intrinsics;
  result.pose = frame.ground_truth.value_or(Eigen::Isometry3d::Identity());
  frames_.push_back({result.index, frame.timestamp, std::nullopt, std::nullopt, result.pose});
  recent_poses_.assign(1, {frame.timestamp, result.pose});
}

bool System::count_depth(const Intrinsics& intrinsics, FrameResult& result) const {
  result.valid_depth_fraction = valid_depth_fraction(intrinsics);
  if (result.valid_depth_fraction >= options_.tracking.min_depth_fraction) return true;
  // Nothing to track against, and a keyframe without depth would only thin the map out.
  result.state = TrackingState::lost;
  result.lost_reason = LostReason::too_little_depth;
  return false;
}

Eigen::Isometry3d System::place_at_ground_truth(const Frame& frame, FrameResult& result, const PhasePrologue& build) {
  const Eigen::Isometry3d pose = required_ground_truth(frame);
  build_frame_pyramid(build);
  count_depth(frame.intrinsics, result);
  return pose;
}

Eigen::Isometry3d System::track_frame(const Frame& frame, FrameResult& result, const PhasePrologue& build) {
  if (options_.poses == PoseSource::ground_truth) return place_at_ground_truth(frame, result, build);
  const Intrinsics& intrinsics = frame.intrinsics;
  const bool two_poses_known = recent_poses_.size() >= 2;
  const Eigen::Isometry3d& previous = recent_poses_.back().second;
  const Eigen::Isometry3d& before_previous = recent_poses_[recent_poses_.size() - (two_poses_known ? 2 : 1)].second;
  const Eigen::Isometry3d initial =
      options_.tracking.constant_velocity && two_poses_known ? constant_velocity(previous, before_previous) : previous;
  // The frame's pyramid is built in the tracking phase's submission, so its depth is counted
  // only after tracking; a frame with too little of it is tracked for nothing, a rare waste
  // that saves every other frame a submission and a host wait.
  const auto start = std::chrono::steady_clock::now();
  const std::optional<PoseCorrection> predicted_motion =
      two_poses_known ? std::optional(motion_between(before_previous, previous)) : std::nullopt;
  const bool large_correction =
      tracks_with_large_correction_schedule(options_.tracking, previous_correction_, predicted_motion);
  Tracker::Result tracked = tracker_->track(*frame_pyramid_, intrinsics, initial, result.index, &build,
                                            previous_correction_.value_or(PoseCorrection{}), large_correction);
  result.tracking_large_correction = large_correction;
  result.tracking_seconds = seconds_since(start);
  if (!count_depth(intrinsics, result)) return initial;
  result.tracking = tracked.losses;
  result.tracking_correction = tracked.correction;
  previous_correction_ = tracked.correction;
  result.tracking_reach_boost = tracked.reach_boost;
  if (tracked.same_rays) {
    result.same_rays_loss_before = tracked.same_rays->first.total();
    result.same_rays_loss_after = tracked.same_rays->second.total();
  }
  if (tracked.loss_rose(options_.tracking.lost_loss_rise)) {
    result.state = TrackingState::lost;
    result.lost_reason = LostReason::loss_rose;
  }
  return tracked.pose;
}

void System::schedule_mapping(FrameResult& result, const Eigen::Isometry3d& pose) {
  if (localising_) return;  // the map stays as it was loaded
  const bool usable = result.lost_reason != LostReason::too_little_depth;
  const MappingDecision decision = decide_mapping(options_.mapping, result.index, usable, pose, last_mapped_pose_);
  result.keyframe = decision.keyframe;
  result.mapped = decision.mapped;
  if (result.mapped) last_mapped_pose_ = pose;
}

void System::map_frame(const Frame& frame, std::unique_ptr<loss::DevicePyramid> pyramid, Eigen::Isometry3d& pose,
                       FrameResult& result, FrameRecord& record) {
  if (localising_) {
    record.relative = pose;
    return;
  }
  const auto start = std::chrono::steady_clock::now();
  if (result.keyframe) {
    record.keyframe = static_cast<uint32_t>(map_->keyframes().size());
    map_->add_keyframe(frame, pose, std::move(pyramid));
    Mapper::StepResult step = mapper_->step(frame.intrinsics, nullptr, nullptr);
    result.local_ba = step.local;
    result.global_ba = step.global;
    pose = map_->keyframes()[*record.keyframe].pose;
  } else if (result.mapped) {
    map_->mark_observed(frame, pose);
    Mapper::StepResult step = mapper_->step(frame.intrinsics, pyramid ? pyramid.get() : frame_pyramid_.get(), &pose);
    result.local_ba = step.local;
    result.global_ba = step.global;
  }
  result.mapping_seconds = seconds_since(start);
  if (!record.keyframe) {
    // The newest keyframe before this frame is the reference of its relative pose.
    record.reference = static_cast<uint32_t>(map_->keyframes().size() - 1);
    record.relative = map_->keyframes()[*record.reference].pose.inverse() * pose;
  }
}

void System::end_frame(const FrameResult& result, const Eigen::Isometry3d& pose, const Frame& frame) {
  recent_poses_.emplace_back(frame.timestamp, pose);
  if (recent_poses_.size() > kDepthMotionPoses) recent_poses_.pop_front();
  if (result.state == TrackingState::lost) {
    lost_frames_.push_back(result.index);
    ++lost_in_a_row_;
  } else {
    lost_in_a_row_ = 0;
  }
  if (options_.tracking.max_lost_frames && lost_in_a_row_ >= options_.tracking.max_lost_frames)
    throw TrackingLost(lost_streak_message(result, frame, options_.tracking));
}

FrameResult System::process(const Frame& given) {
  wait_until_mapped();
  Frame moved;
  const Frame& frame = at_colour_time(given, moved);
  const PhasePrologue build = stage_host_frame(frame);
  StagedFrame staged{&frame, {}};
  return process_staged(staged, build);
}

FrameResult System::process(const DeviceFrame& frame) {
  wait_until_mapped();
  const PhasePrologue build = stage_device_frame(frame);
  StagedFrame staged{nullptr, metadata_of(frame)};
  return process_staged(staged, build);
}

FrameResult System::process_staged(StagedFrame& staged, const PhasePrologue& build) {
  const Frame& frame = staged.frame();
  FrameResult result = begin_frame(frame);
  if (!map_ || (localising_ && frames_.empty())) {
    build_frame_pyramid(build);
    result.valid_depth_fraction = valid_depth_fraction(frame.intrinsics);
    if (!map_)
      start_map(staged.frame(), keep_images(staged), result);
    else
      place_first_localised_frame(frame, result);
    return result;
  }
  Eigen::Isometry3d pose = track_frame(frame, result, build);
  schedule_mapping(result, pose);
  FrameRecord record{result.index, frame.timestamp, std::nullopt, std::nullopt, Eigen::Isometry3d::Identity()};
  // Mapping runs before the next frame is staged: a frame that does not become a keyframe is
  // mapped from frame_pyramid_ itself.
  std::unique_ptr<loss::DevicePyramid> pyramid;
  if (result.keyframe)
    pyramid = keep_images(staged);
  else if (result.mapped)
    fetch_host_images(staged);
  map_frame(staged.frame(), std::move(pyramid), pose, result, record);
  frames_.push_back(record);
  result.pose = pose;
  end_frame(result, pose, frame);
  return result;
}

FrameResult System::track(const Frame& given) {
  if (!options_.mapping.asynchronous || localising_ || !map_) return process(given);
  Frame moved;
  const Frame& frame = at_colour_time(given, moved);
  StagedFrame staged{&frame, {}};
  return track_staged(staged);
}

FrameResult System::track(const DeviceFrame& frame) {
  if (!options_.mapping.asynchronous || localising_ || !map_) return process(frame);
  StagedFrame staged{nullptr, metadata_of(frame)};
  // Staged inside track_staged's turn: the worker may be using the queue.
  return track_staged(staged, &frame);
}

FrameResult System::track_staged(StagedFrame& staged, const DeviceFrame* device_frame) {
  if (!worker_) {
    worker_ = std::make_unique<Worker>();
    worker_->thread = std::thread([this] { run_worker(); });
  }
  {
    // Backpressure: a full queue waits for the worker to take a frame.
    std::unique_lock lock(worker_->mutex);
    worker_->changed.wait(lock, [&] { return worker_->error || worker_->queued_mapping < options_.mapping.queue_length; });
  }
  rethrow_mapping_error();
  const Frame& frame = staged.frame();
  FrameResult result;
  Eigen::Isometry3d pose;
  std::unique_ptr<loss::DevicePyramid> pyramid;
  {
    // The frame's build, its tracking and the fetch of its images use the queue too.
    Turn turn(*turns_, true);
    const PhasePrologue build = device_frame ? stage_device_frame(*device_frame) : stage_host_frame(frame);
    result = begin_frame(frame);
    pose = track_frame(frame, result, build);
    schedule_mapping(result, pose);
    frames_.push_back({result.index, frame.timestamp, std::nullopt, std::nullopt, pose});
    if (result.mapped) pyramid = keep_images(staged);
  }
  result.pose = pose;
  MappingWork work{result, pose, Frame{}, {}};
  if (result.mapped) {
    work.frame = staged.frame();
    work.pyramid = std::move(pyramid);
  }
  {
    std::lock_guard lock(worker_->mutex);
    if (result.mapped) ++worker_->queued_mapping;
    worker_->queue.push_back(std::move(work));
  }
  worker_->changed.notify_all();
  end_frame(result, pose, frame);
  return result;
}

void System::run_worker() {
  Worker& worker = *worker_;
  for (;;) {
    MappingWork work;
    {
      std::unique_lock lock(worker.mutex);
      worker.changed.wait(lock, [&] { return worker.stop || !worker.queue.empty(); });
      if (worker.stop) return;
      work = std::move(worker.queue.front());
      worker.queue.pop_front();
      if (work.result.mapped) --worker.queued_mapping;
      worker.busy = true;
    }
    worker.changed.notify_all();
    FrameResult result = work.result;
    std::exception_ptr error;
    try {
      Turn turn(*turns_, false);
      mapper_->set_phase_boundary([&turn] { turn.yield(); });
      FrameRecord record = frames_[result.index];
      try {
        map_frame(work.frame, std::move(work.pyramid), work.pose, result, record);
      } catch (...) {
        mapper_->set_phase_boundary({});
        throw;
      }
      mapper_->set_phase_boundary({});
      frames_[result.index] = record;
      result.pose = work.pose;
      result.mapping_seconds = turn.held_seconds();
    } catch (...) {
      error = std::current_exception();
    }
    {
      std::lock_guard lock(worker.mutex);
      worker.busy = false;
      if (error) {
        worker.error = error;
        worker.error_frame = result.index;
        worker.queue.clear();
        worker.queued_mapping = 0;
      } else if (result.mapped) {
        worker.finished.push_back(result);
      }
    }
    worker.changed.notify_all();
    if (error) return;
  }
}

void System::rethrow_mapping_error() const {
  if (!worker_) return;
  std::exception_ptr error;
  uint32_t frame = 0;
  {
    std::lock_guard lock(worker_->mutex);
    error = worker_->error;
    frame = worker_->error_frame;
  }
  if (!error) return;
  try {
    std::rethrow_exception(error);
  } catch (const std::exception& e) {
    throw std::runtime_error("mapping frame " + std::to_string(frame) + " (asynchronously): " + e.what());
  }
}

void System::wait_until_mapped() {
  if (!worker_) return;
  {
    std::unique_lock lock(worker_->mutex);
    worker_->changed.wait(lock, [&] { return worker_->error || (worker_->queue.empty() && !worker_->busy); });
  }
  rethrow_mapping_error();
}

std::vector<FrameResult> System::take_mapped_results() {
  if (!worker_) return {};
  std::lock_guard lock(worker_->mutex);
  return std::exchange(worker_->finished, {});
}

size_t System::frames_awaiting_mapping() const {
  if (!worker_) return 0;
  std::lock_guard lock(worker_->mutex);
  return worker_->queue.size() + (worker_->busy ? 1 : 0);
}

void System::stop_worker() {
  if (!worker_) return;
  {
    std::lock_guard lock(worker_->mutex);
    worker_->stop = true;
    worker_->queue.clear();
    worker_->queued_mapping = 0;
  }
  worker_->changed.notify_all();
  // The frame being mapped finishes; the worker stops before the next.
  worker_->thread.join();
  worker_.reset();
}

void System::load_map(std::unique_ptr<Map> map) {
  if (options_.poses == PoseSource::ground_truth)
    throw std::invalid_argument("poses: ground_truth places every frame at its ground truth, so there is nothing to "
                                "localise against a loaded map; use poses: tracked");
  if (!map) throw std::invalid_argument("load_map: no map");
  localisation_options(map->options(), options_);
  const SlamOptions& built = map->options();
  const uint32_t capacity = built.max_rays();
  const uint32_t tracking_rays = most_tracking_rays(options_.tracking);
  if (tracking_rays > capacity)
    throw std::invalid_argument("tracking.rays (" + std::to_string(tracking_rays) +
                                ", the most of tracking.rays and its schedules' rays) exceeds the " +
                                std::to_string(capacity) + " rays the map's renderer was built for");
  stop_worker();
  mapper_.reset();
  tracker_.reset();
  map_ = std::move(map);
  map_->recorder().set_profiling(kernel_profiling_);
  tracker_ = std::make_unique<Tracker>(*map_, options_.tracking);
  localising_ = true;
  clear_stream();
}

void System::clear_stream() {
  frames_.clear();
  intrinsics_ = Intrinsics{};
  last_mapped_pose_ = Eigen::Isometry3d::Identity();
  recent_poses_.clear();
  previous_correction_.reset();
  lost_frames_.clear();
  lost_in_a_row_ = 0;
}

void System::reset() {
  stop_worker();
  if (!localising_) {
    // The tracker and the mapper refer to the map.
    mapper_.reset();
    tracker_.reset();
    map_.reset();
  }
  clear_stream();
}

void System::set_kernel_profiling(bool enabled) {
  Turn turn(*turns_, true);
  kernel_profiling_ = enabled;
  if (map_) map_->recorder().set_profiling(enabled);
  if (frame_recorder_) frame_recorder_->set_profiling(enabled);
}

std::vector<gpu::Recorder::SectionProfile> System::kernel_profiles() const {
  Turn turn(*turns_, true);
  std::vector<gpu::Recorder::SectionProfile> sections;
  if (map_) sections = map_->recorder().section_profiles();
  if (frame_recorder_)
    sections.insert(sections.end(), frame_recorder_->section_profiles().begin(), frame_recorder_->section_profiles().end());
  return sections;
}

PhaseLosses System::refine_map() {
  wait_until_mapped();
  if (!map_ || localising_)
    throw std::logic_error(map_ ? "refine_map: a loaded map stays frozen" : "refine_map: no map yet (no frame processed)");
  Turn turn(*turns_, true);
  return mapper_->global_ba(intrinsics_);
}

std::vector<TrajectoryPose> System::trajectory() const {
  Turn turn(*turns_, true);
  std::vector<TrajectoryPose> poses;
  if (!map_) return poses;
  const auto& keyframes = map_->keyframes();
  for (const FrameRecord& f : frames_) {
    TrajectoryPose p;
    p.index = f.index;
    p.timestamp = f.timestamp;
    p.keyframe = f.keyframe.has_value();
    if (f.keyframe)
      p.pose = keyframes[*f.keyframe].pose;
    else if (f.reference)
      p.pose = orthonormalised(keyframes[*f.reference].pose * f.relative);
    else
      p.pose = f.relative;
    poses.push_back(p);
  }
  return poses;
}

}  // namespace slaim::slam
