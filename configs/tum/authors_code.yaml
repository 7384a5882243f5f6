# TUM RGB-D with the settings of the authors' public code where they differ from the paper's
# text (configs/tum/tum.yaml: 15 tracking iterations, 15 + 15 mapping iterations, lambda_KL 10).
# Tracking: 20 iterations at pyramid level 2, 20 at level 1, 10 at level 0, the hash grid
# limited to 30 % and 50 % of its levels at the coarse ones, the translation learning rate
# scaled 0.2 / 0.4 / 1, the pose stepped every 5 / 5 / 1 iterations from accumulated gradients,
# loss pixels at least 40 px from the border, KL weight 0.001, and the pose returned is the
# finest level's lowest-loss one (their tracker's "IF loss").
# Mapping, every frame: 16 iterations over the recent window with the decoders fixed, then
# 40 + 30 + 30 over all keyframes at levels 2..0 (grid levels 10 % / 50 % / 100 %, colour
# weighted 0.01 / 0.01 / 1 and depth 0.5 / 0.5 / 1, pose learning rates scaled 0.01 / 0.01 / 0.5,
# poses stepped every 20 / 10 / 5 iterations), KL weight 0.5; sigma_d 1 cm, S = 10000.
# Pose learning rates: tracking 5e-4 (translation) and 2e-3 (rotation); mapping 5e-4 and 2e-3,
# translation scaled 0.01 / 0.01 / 0.5 and rotation 0.02 / 0.02 / 0.5 over the global levels.
# 4096 mapping rays, 300 iterations on the first frame.
# Depth at the coarse pyramid levels: the colour's 5-tap weights over the valid measured depths
# (their pyramid convolution blurs depth like colour), not the paper's median filter.
# Marching: the whole ray from the near plane through a density-driven occupancy grid, cone
# steps of 0.004, 32 samples within 5 cm of the measured depth.
# Not reproduced: the authors' code also resizes the cropped images to 512x384; it updates
# the occupancy grid every 16 steps (instant-ngp's), here every 5 mapping iterations.
# tracking.reach_margin off, as in their code.
inherit_from: tum.yaml
render:
  depth_band: 0.0
  cone_angle: 0.004
  guided_samples: 32
  fine_band: 0.05
  occupancy_update_interval: 5
loss:
  sigma: 0.01
  sharpness: 10000.0
  depth_reduce: gaussian
tracking:
  # Its own schedule is the longer one at every frame.
  large_correction_translation: 0.0
  large_correction_rotation_degrees: 0.0
  reach_margin: 0.0
  pyramid_level: 2
  border_margin: 40
  keep_best_pose: true
  lambda_kl: 0.001
  translation_learning_rate: 0.0005
  rotation_learning_rate: 0.002
  schedule:
    iterations: [20, 20, 10]
    max_grid_fraction: [0.3, 0.5, 1.0]
    translation_learning_rate_scale: [0.2, 0.4, 1.0]
    pose_update_interval: [5, 5, 1]
mapping:
  interval: 1
  rays: 4096
  first_frame_iterations: 300
  translation_learning_rate: 0.0005
  rotation_learning_rate: 0.002
  pyramid_level: 2
  lambda_kl: 0.5
  local_freeze_decoders: true
  local_schedule:
    iterations: [16]
  global_schedule:
    iterations: [40, 30, 30]
    max_grid_fraction: [0.1, 0.5, 1.0]
    colour_weight: [0.01, 0.01, 1.0]
    depth_weight: [0.5, 0.5, 1.0]
    rotation_learning_rate_scale: [0.02, 0.02, 0.5]
    translation_learning_rate_scale: [0.01, 0.01, 0.5]
    pose_update_interval: [20, 10, 5]
