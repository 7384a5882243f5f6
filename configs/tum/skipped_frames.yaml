# TUM RGB-D with large motion between frames (frames skipped, a fast camera): the TUM settings
# (tum.yaml) with a longer tracking schedule for the frame after one whose pose tracking
# corrected by more than 1.5 cm or 1 degree (and for the first frame tracked): 20 / 20 / 10
# iterations over GPL 2 / 1 / 0 with the pose stepped every 5 / 5 / 1 from accumulated gradients
# (the authors' code's tracking schedule), so that the coarse levels step from five draws of loss
# pixels where the constant-velocity guess is centimetres off. Every 5th frame of the fr1/xyz
# subset, seeds 1-4: 4.6-6.8 cm with the pyramid (mean 5.65) and 5.1-7.0 cm without
# coarse-to-fine (mean 5.73), below Open3D's 7.76 cm at every seed, where tum.yaml's pyramid
# reached 5.8-22.2 cm. At every frame the corrections of tum.yaml pass these limits on a third
# of the frames, which then cost 2.8 against 1.7 s of tracking a frame for no gain (0.97 against
# 0.83 cm over the first 30 frames), so tum.yaml keeps it off. See the README's Frame skipping.
inherit_from: tum.yaml
tracking:
  large_correction_translation: 0.015
  large_correction_rotation_degrees: 1.0
  large_correction_schedule:
    iterations: [20, 20, 10]
    pose_update_interval: [5, 5, 1]
