# Every setting of `slaim run` with the paper's defaults (Sec. 3.5 and the supplement); dataset
# configs inherit from this file and override what differs.
seed: 1
coarse_to_fine: pyramid      # pyramid (SLAIM) | max_grid (MG ablation) | none
poses: tracked               # tracked (SLAM) | ground_truth: every frame placed at its ground-truth pose and kept there (mapping from known poses)
max_grid_level_step: 4       # MG: hash-grid levels dropped per schedule level
scene:
  margin: 1.0                # metres around the first frame's points when no box is given
  max_box_side: 30.0         # metres; a larger box from the first frame's depth is an error
  cell_size: 0.02            # metres per finest hash-grid cell
field:
  levels: 16                 # levels x features_per_level: a multiple of 4
  features_per_level: 2
  log2_table_size: 16
  base_resolution: 16
  geometry_hidden: 32        # widths are multiples of 4: the kernels move four floats at a time
  color_hidden: 32
  seed: 1
render:
  step: 0.0016914558         # sqrt(3) / 1024 in unit-cube lengths
  max_samples_per_ray: 128
  grid_resolution: 128
  transmittance_floor: 0.0001
  z_near: 0.05
  z_far: 12.0
  depth_band: 0.25          # rays with measured depth d march only d +- depth_band (metres); 0 = the whole ray from z_near
  depth_band_behind: 0.0    # depth_band 0: rays with measured depth d end at d + depth_band_behind (metres); 0 = at z_far
  cone_angle: 0.0            # steps grow with distance: dt = clamp(distance * cone_angle, step, a cell's diagonal); 0 = fixed (authors: 0.004)
  guided_samples: 0          # samples evenly spaced within fine_band of the measured depth, reserved in the budget; 0 = off (authors: 32)
  fine_band: 0.05            # metres either side of the measured depth (authors: 0.05, ScanNet 0.1)
  coarse_skip: true          # cross empty coarse cells (8^3 fine cells) in one jump; same samples
  occupancy_update_interval: 0  # mapping iterations per density update of the grid; 0 = keyframe-forced cells only
  occupancy_decay: 0.95      # v = max(decay * v, sigma * dt)
  occupancy_threshold: 0.01  # occupied when v > min(threshold, mean v)
  occupancy_seed: 0.02       # v of a cell when a keyframe's frustum first covers it
loss:
  lambda_depth: 1.0
  depth_reduce: median       # depth above pyramid level 0: median (paper's text) | gaussian (the colour's weights over valid depth; authors' code)
  lambda_kl: 10.0
  target: sech2              # sech2 (SLAIM) | gaussian (DS-NeRF) | none
  sharpness: 10000.0
  sigma: 0.02
  log_epsilon: 0.00001
tracking:
  iterations: 12
  rays: 1024
  pyramid_level: 2
  rotation_learning_rate: 0.001
  translation_learning_rate: 0.001
  constant_velocity: true
  keep_best_pose: false      # true: the finest level's lowest-loss pose, not the last step's (the authors' code)
  # A frame after the first is lost when its depth is valid on fewer than this share of its
  # pixels (it is then neither tracked nor mapped), or when tracking makes its loss worse: more
  # than lost_loss_rise above the finest level's first loss, on the same rays.
  min_depth_fraction: 0.01
  lost_loss_rise: 0.1
  max_lost_frames: 10          # that many lost frames in a row stop the run (0: never stop)
mapping:
  keyframe_interval: 5
  interval: 1
  # A frame is mapped whatever `interval` says once the camera has moved this far from where the
  # last mapped frame was tracked (metres, degrees); 0: interval alone decides.
  max_unmapped_translation: 0.0
  max_unmapped_rotation_degrees: 0.0
  first_frame_iterations: 200
  local_iterations: 15
  global_iterations: 15
  local_window: 5
  rays: 2048
  pyramid_level: 2
  pose_update_interval: 5
  rotation_learning_rate: 0.0005
  translation_learning_rate: 0.0005
  network_learning_rate: 0.01
  max_keyframes: 256
  keyframe_memory_mb: 2048
  occupancy_dilation: 2
  # true: tracking returns a frame's pose before its mapping, which runs on a worker thread
  # (slam::System::track); false: each frame is tracked then mapped (System::process).
  asynchronous: false
  queue_length: 2            # asynchronous: frames whose mapping may wait before tracking waits for it
output:
  mesh_voxel_size: 0.02      # metres between marching-cubes samples
  checkpoint: true
  views: 4                   # keyframes rendered into views/ at the end (0 = none)
  view_width: 320            # pixels; never above the input width
  quality_views: 8           # non-keyframes rendered against their input for metrics.json's view_quality (0 = off);
                             # at the input resolution, (width / view_width)^2 times a view's cost each
  guided_quality_views: false  # true: each also rendered with its input depth guiding the samples, as mapping's rays are (twice the cost)
  kernel_profile: false        # true: metrics.json gets each phase's device time per kernel (GPU timestamps; a timestamp after every command)
