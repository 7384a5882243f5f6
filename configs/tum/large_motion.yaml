# TUM RGB-D for large motion between frames: the TUM settings (tum.yaml, its whole-ray march
# included) with a tracking schedule that reaches further. Measured on every 5th frame of the
# fr1/xyz subset (30 frames, 5.6 cm and 2.6 deg between frames): ATE 4.23 cm, where the TUM
# settings lose track (17-27 cm) and the pyramid with this schedule reaches 4.71 cm (without
# keep_best_pose: 4.49 and 5.22 cm; with the band march of before: 4.45 and 9.93 cm). Not yet measured at every frame; with the pyramid and
# the band march the same schedule gave 1.56 cm over the first 30 frames against 0.72 cm for
# tum.yaml then, so use tum.yaml for ordinary sequences.
# - The KL term only at the finest level: at lambda_KL 10 it is 98 % of the tracking loss, and
#   its well is a few centimetres wide.
# - Learning rates 0.01 scaled 1 / 0.3 / 0.1 over the three stages (about 7 cm of reach).
# - 8192 rays in the first stage.
# - The finest level's lowest-loss pose is returned (keep_best_pose, the authors' tracker's).
# Without coarse-to-fine: with it, the stride-5 run above tracks worse.
# Its rates reach far already: tracking.reach_margin off.
inherit_from: tum.yaml
coarse_to_fine: none
tracking:
  # Its own schedule reaches far at every frame.
  large_correction_translation: 0.0
  large_correction_rotation_degrees: 0.0
  reach_margin: 0.0
  rotation_learning_rate: 0.01
  translation_learning_rate: 0.01
  schedule:
    iterations: [5, 5, 5]
    kl_weight: [0.0, 0.0, 1.0]
    rays: [8192, 2048, 2048]
    rotation_learning_rate_scale: [1.0, 0.3, 0.1]
    translation_learning_rate_scale: [1.0, 0.3, 0.1]
  keep_best_pose: true
# Mapping as measured above: every frame, local BA over GPL 2..0 with the decoders trained, not
# tum.yaml's.
mapping:
  interval: 1
  local_freeze_decoders: false
  local_schedule:
    iterations: [5, 5, 5]
