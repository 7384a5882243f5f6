# TUM RGB-D with large motion between frames (frames skipped, a fast camera): the TUM settings
# (tum.yaml) with the longer tracking schedule of tum.yaml (20 / 20 / 10 iterations over GPL 2 /
# 1 / 0, the pose stepped every 5 / 5 / 1 from accumulated gradients) after smaller corrections:
# 1.5 cm or 1 degree instead of 3 cm or 1.5 degrees. Every 5th frame of the fr1/xyz subset, seeds
# 1-4: 4.6-6.8 cm with the pyramid (mean 5.65) and 5.1-7.0 cm without coarse-to-fine (mean 5.73).
# At every frame the TUM settings' own corrections pass these limits on a third of the frames,
# which then cost 2.8 against 1.7 s of tracking a frame for no gain (0.97 against 0.83 cm over the
# first 30 frames). See the README's Frame skipping.
inherit_from: tum.yaml
tracking:
  large_correction_translation: 0.015
  large_correction_rotation_degrees: 1.0
