# TUM RGB-D with the supplement's settings: 15 tracking iterations over GPL 2, 15 local + 15
# global mapping iterations, 2048 rays, S = 10000, sigma_d = 2 cm, lambda_KL = 10, 2 cm cells.
# Marching as the paper does: the whole ray through the occupancy grid, its cells from the
# field's density, cone steps of 0.004 and 32 samples within 5 cm of the measured depth (the
# authors' code's), ending 25 cm behind the depth. Departure from the text: lambda_KL 0.5 in
# mapping (the authors' code's), since at 10 the whole-ray march turns the colour white. Measured
# on the 150-frame fr1/xyz subset against the band march (depth_band 0.25, lambda_KL 10 in
# mapping): see the README's Marching and free space.
# Local BA as the authors' code runs it: the decoders held fixed and the pyramid's finest level
# only (mapping.local_freeze_decoders, mapping.local_schedule); global BA keeps GPL 2 and trains
# the whole field. A seventh less time a frame at the same accuracy; held fixed at every level
# instead, the pyramid loses every 5th frame. See the README's Status.
# Not in the paper: tracking's learning rates are raised when the last frame's correction times
# 3 is more than they reach (tracking.reach_margin), so that skipped frames or fast motion keep
# track; see the README's Frame skipping.
# Mapping every second frame, and every frame the camera has moved more than 4 cm or 2 degrees
# from where the last mapped frame was tracked (the paper maps "every X frames" and gives no X
# for TUM; the authors' code maps every frame). On the fr1/xyz subset that maps 60 % of the
# frames (90 of 150, none of them by motion) at 4.68 against 7.01 s a frame and 1.80 against
# 1.77 cm ATE; at every 5th frame, where the camera moves 6 cm and 2.3 degrees between frames,
# 28-29 of the 30 frames. See the README's Mapping by motion.
# Not in the paper: the frame after one whose pose tracking moved more than 3 cm or 1.5 degrees
# from the constant-velocity guess, and the first frame tracked, run the authors' code's tracking
# schedule (20 / 20 / 10 iterations over GPL 2 / 1 / 0, the pose stepped every 5 / 5 / 1 from
# accumulated gradients) instead of the 15 single-draw steps. At every frame of the fr1/xyz
# subset 4 of 149 corrections pass those limits (1.79 cm ATE, 4.83 s a frame); at every 5th frame
# most do, and there the pyramid tracked to 3.9-7.9 cm over seeds 1-4 (mean 5.1; depth not yet
# moved) where its coarse steps from one draw of 12 loss pixels reached 5.8-22.2 cm. See the
# README's Frame skipping.
# Not in the paper: each frame's depth is moved to its colour image's time (the Kinect's depth
# comes 8-20 ms before its colour) by the camera's motion over the last four frames; on the
# fr1/xyz subset 1.65-1.71 against 1.79 cm ATE, 17.8-17.9 against 17.5 dB; at every 5th frame
# the pyramid 3.1-4.4 cm over seeds 1-4 (mean 4.0). See the README's Depth and colour times.
inherit_from: ../base.yaml
align_depth_to_colour_time: true
render:
  depth_band: 0.0
  depth_band_behind: 0.25
  cone_angle: 0.004
  guided_samples: 32
  fine_band: 0.05
  occupancy_update_interval: 5
dataset:
  type: tum
  crop: 8
scene:
  cell_size: 0.02
loss:
  sharpness: 10000.0
  sigma: 0.02
  lambda_kl: 10.0
tracking:
  iterations: 15
  rays: 2048
  pyramid_level: 2
  reach_margin: 3.0
  large_correction_translation: 0.03
  large_correction_rotation_degrees: 1.5
  large_correction_schedule:
    iterations: [20, 20, 10]
    pose_update_interval: [5, 5, 1]
mapping:
  lambda_kl: 0.5
  rays: 2048
  local_iterations: 15
  global_iterations: 15
  local_window: 5
  pyramid_level: 2
  interval: 2
  max_unmapped_translation: 0.04
  max_unmapped_rotation_degrees: 2.0
  local_freeze_decoders: true
  local_schedule:
    iterations: [0, 0, 15]
