#pragma once
// Settings of the SLAM system (paper Sec. 3.3-3.4 and the supplement's hyperparameters) as
// plain structs; slaim::io reads them from a configuration (io/slam_options.hpp), so the core
// needs no YAML.
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

#include "slaim/field/neural_field.hpp"
#include "slaim/render/renderer.hpp"

namespace slaim::slam {

// How the coarse-to-fine schedule is realised: the Gaussian pyramid of the loss (SLAIM), the
// maximum hash-grid level (the paper's MG ablation), or not at all.
enum class CoarseToFine { pyramid, max_grid, none };
const char* to_string(CoarseToFine mode);

// Where the frames' poses come from: tracking (SLAM), or each frame's ground truth, for a map
// built from known poses (motion capture, an offline trajectory), or to measure the map apart
// from tracking's errors. With ground_truth no frame is tracked and BA keeps every pose as
// given: only the map is optimised.
enum class PoseSource { tracked, ground_truth };
const char* to_string(PoseSource source);

// Settings of a phase that change with the coarse-to-fine level, one value per level, listed
// coarsest level first (the authors' code schedules its phases so). Lists given must have the
// same length, which then sets the phase's coarsest level; an empty list keeps the phase's
// single setting (iterations split evenly, every grid level or the MG rule, factors of 1).
struct LevelSchedule {
  std::vector<uint32_t> iterations;
  std::vector<double> max_grid_fraction;  // share of the hash-grid levels active, rounded up
  std::vector<double> rotation_learning_rate_scale, translation_learning_rate_scale;
  std::vector<double> colour_weight, depth_weight;  // multiply the colour and the depth loss
  std::vector<double> kl_weight;                    // multiplies the phase's KL weight (lambda_KL)
  std::vector<uint32_t> pose_update_interval;       // iterations of accumulated pose gradients per step, per level
  std::vector<uint32_t> rays;                       // rays per iteration, in place of the phase's
  bool empty() const {
    return iterations.empty() && max_grid_fraction.empty() && rotation_learning_rate_scale.empty() &&
           translation_learning_rate_scale.empty() && colour_weight.empty() && depth_weight.empty() &&
           kl_weight.empty() && pose_update_interval.empty() && rays.empty();
  }
};

// The most rays an iteration of a phase renders: its own rays or its schedule's.
uint32_t most_rays(uint32_t phase_rays, const LevelSchedule& schedule);

struct TrackingOptions {
  uint32_t iterations = 12;     // per frame, split evenly over pyramid levels pyramid_level..0
  uint32_t rays = 1024;         // N_t, rays per iteration
  uint32_t pyramid_level = 2;   // GPL: the coarsest level of the schedule
  double rotation_learning_rate = 1e-3;     // radians per Adam step (about)
  double translation_learning_rate = 1e-3;  // metres per Adam step (about)
  bool constant_velocity = true;  // P_t = P_{t-1} P_{t-2}^-1 P_{t-1}; otherwise P_t = P_{t-1}
  // A frame with valid depth on fewer than this share of its pixels is lost: it is not tracked
  // (it keeps the predicted pose) nor mapped.
  double min_depth_fraction = 0.01;
  // That many lost frames in a row stop the system (System::process throws TrackingLost);
  // 0: never stop.
  uint32_t max_lost_frames = 10;
  // A tracked frame is lost when its loss on the same rays rose by more than this fraction over
  // the finest level (converged poses move it by a few per cent either way).
  double lost_loss_rise = 0.1;
  LevelSchedule schedule;
  // Level-0 pixels kept between a loss pixel's receptive field and the image border.
  uint32_t border_margin = 0;
  // Above pyramid level 0, loss pixels are drawn in tiles of loss_tile x loss_tile adjacent
  // pixels whose receptive fields share rays (loss::TileLayout): at level 2 and 2048 rays,
  // tiles of 4 give 48 loss pixels where lone pixels give 12. 1: each pixel alone.
  uint32_t loss_tile = 1;
  std::optional<double> lambda_kl;  // the KL weight while tracking; absent: loss.lambda_kl
  // The pose returned is the one of the finest level's iterations whose loss was lowest (the
  // authors' code), not the pose after the last step; the last iteration then evaluates it on
  // the finest level's first rays, for the lost check.
  bool keep_best_pose = false;
  // Each stage above the finest ends by evaluating its pose on its first iteration's rays; the
  // next stage goes on from whichever of the stage's start and end poses has the lower loss
  // there. Adam's first steps move the pose by about the learning rate whatever the gradient,
  // so a coarse stage started near the optimum walks away from it; this keeps the start then.
  // One more iteration per coarse stage.
  bool revert_worse_stages = false;
  // The pose Adam's epsilon (in loss units per radian or metre). Near 0, every step moves each
  // pose coordinate by about its learning rate however small or noisy its gradient; near the
  // gradient's size it shrinks the steps of coordinates whose gradient is small.
  double adam_epsilon = 1e-12;
  // A frame's pose is predicted about as well as the last one's was: when the last frame's
  // correction (tracking moved its pose that far from the prediction) times reach_margin is
  // more than the phase's learning rates can reach, the phase's first steps are raised to reach
  // it (slam::widen_reach), at most max_reach_boost times the configured rates. 0: off.
  double reach_margin = 0;
  double max_reach_boost = 10;
  // A frame whose pose the constant-velocity guess predicts badly is tracked with a longer
  // schedule: the frame after one that tracking moved farther from its prediction than
  // large_correction_translation (metres) or large_correction_rotation_degrees (each the
  // largest coordinate of the pose offset, as PoseCorrection measures it), and the first frame
  // tracked, which has no velocity to predict from, run large_correction_schedule in place of
  // `schedule`. These two and the large_motion limits below all 0: off, and
  // large_correction_schedule is not used.
  double large_correction_translation = 0;
  double large_correction_rotation_degrees = 0;
  // A frame whose predicted motion (the constant-velocity step: how far, by distance and angle,
  // the last frame's pose is from the one before) is more than large_motion_translation (metres)
  // or large_motion_rotation_degrees runs large_correction_schedule too: frames skipped or a fast
  // camera leave the guess off by about as much as the camera moves. Both 0: no motion limit.
  double large_motion_translation = 0;
  double large_motion_rotation_degrees = 0;
  LevelSchedule large_correction_schedule;
  bool large_correction_on() const {
    return large_correction_translation > 0 || large_correction_rotation_degrees > 0 || large_motion_translation > 0 ||
           large_motion_rotation_degrees > 0;
  }
  // The schedules a tracking phase may run, with their keys: `schedule`, and
  // large_correction_schedule when it is on.
  std::vector<std::pair<const LevelSchedule*, const char*>> schedules() const;
};

// The most rays a tracking iteration renders, over every schedule tracking may run.
uint32_t most_tracking_rays(const TrackingOptions& tracking);

struct MappingOptions {
  uint32_t keyframe_interval = 5;         // a keyframe every K frames (frame 0 is one)
  uint32_t interval = 1;                  // a mapping step every this many frames
  // A frame is mapped whatever `interval` says once the camera has moved this far from where the
  // last mapped frame was tracked (metres, degrees), so that a fast camera has every frame
  // mapped and a slow one every interval-th. 0: interval alone decides.
  double max_unmapped_translation = 0;
  double max_unmapped_rotation_degrees = 0;
  uint32_t first_frame_iterations = 200;  // the initial mapping on frame 0 alone
  uint32_t local_iterations = 15;         // local BA per mapping step (0: global BA only)
  uint32_t global_iterations = 15;        // global BA per mapping step (0: local BA only)
  // Global BA steps over every keyframe after the stream's last frame, before the outputs are
  // written (slaim run; System::refine_map), so that the mesh and the views come from a map
  // fitted to all its keyframes as long as the first ones were. Not in the paper. 0: none.
  uint32_t final_global_steps = 0;
  uint32_t local_window = 5;              // M: the M-1 newest keyframes plus the current frame
  uint32_t rays = 2048;                   // N_m, rays per iteration
  uint32_t pyramid_level = 2;             // GPL of each BA phase
  uint32_t pose_update_interval = 5;      // k_p: iterations of accumulated pose gradients per pose step
  double rotation_learning_rate = 5e-4;
  double translation_learning_rate = 5e-4;
  float network_learning_rate = 1e-2f;
  uint32_t max_keyframes = 256;            // pose slots allocated on the device
  double keyframe_memory_mb = 2048;        // device memory for keyframe pyramids; beyond it older keyframes are thinned
  uint32_t occupancy_dilation = 2;         // cells around every back-projected depth sample
  LevelSchedule local_schedule, global_schedule;
  bool local_freeze_decoders = false;      // local BA steps the hash grid and the poses only
  uint32_t loss_tile = 1;                  // as TrackingOptions::loss_tile, for mapping's draws
  std::optional<double> lambda_kl;         // the KL weight while mapping; absent: loss.lambda_kl
  // System::track returns once a frame is tracked and its mapping runs on the system's worker
  // thread (System::process stays sequential); off: track maps before it returns, as process.
  bool asynchronous = false;
  // Asynchronous mapping: frames whose mapping may wait in the queue; track waits for the worker
  // beyond that, so mapping lags tracking by a bounded number of frames.
  uint32_t queue_length = 2;
};

struct SceneOptions {
  // Box in metres; absent: from the first frame's back-projected depth plus `margin`.
  std::optional<Eigen::Vector3d> box_min, box_max;
  double margin = 1.0;       // metres on every side of the first frame's points
  // The largest side a box from the first frame's depth may have: indoor RGB-D sees a few
  // metres, so a larger box means depth read at the wrong scale (or a margin far too wide).
  double max_box_side = 30.0;
  double cell_size = 0.02;   // metres per finest hash-grid cell (2 cm TUM, 1 cm Replica, 4 cm ScanNet)
};

struct SlamOptions {
  uint64_t seed = 1;
  CoarseToFine coarse_to_fine = CoarseToFine::pyramid;
  uint32_t max_grid_level_step = 4;  // MG: levels dropped per schedule level
  PoseSource poses = PoseSource::tracked;
  // Each host frame's depth moved to its colour image's time (slam/depth_time.hpp) by the
  // camera's motion over its last frames, taken as uniform, once two poses are known.
  bool align_depth_to_colour_time = false;
  SceneOptions scene;
  field::FieldConfig field;          // finest_resolution is set from the box and scene.cell_size
  render::RenderOptions render;
  loss::LossOptions loss;
  TrackingOptions tracking;
  MappingOptions mapping;

  // Throws std::invalid_argument naming the setting that is inconsistent.
  void validate() const;
  // The most rays any iteration renders: tracking.rays, mapping.rays and their schedules' rays.
  uint32_t max_rays() const;
  // The most patch-major positions (loss pixels x their receptive fields) of any iteration's
  // batch: more than its rays where tiles of loss pixels share them.
  uint32_t max_patch_positions() const;
};

// A map built with `map` options, to be tracked against with the settings of `run`: the map's
// options with the run's tracking and loss settings (and seed). Throws std::invalid_argument
// naming the first setting whose values differ in a way that changes how the map renders
// (field shape, scene cell size and box, render settings, coarse-to-fine mode). The message
// names the key and both values.
SlamOptions localisation_options(const SlamOptions& map, const SlamOptions& run);

// The paper's default settings (Sec. 3.5): 1024 / 2048 rays, 12 tracking and 30 mapping iterations.
SlamOptions paper_default_options();

}  // namespace slaim::slam
