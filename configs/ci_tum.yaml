# The first 30 frames of the shared TUM fr1/xyz subset with reduced work, for CI.
inherit_from: tum/tum.yaml
dataset:
  path: ../../shared/data/tum_fr1_xyz_150
  max_frames: 30
  crop: 16
field:
  log2_table_size: 14
render:
  grid_resolution: 64
tracking:
  # Its schedule of 8 iterations over GPL 1 at every frame, as the bound was set with.
  large_correction_translation: 0.0
  large_correction_rotation_degrees: 0.0
  # With 256 rays the pose gradients are noisy and raised rates walk the pose off: the first
  # 30 frames reached 1.30-2.97 cm with margins of 1.5-3 against 0.78-0.87 cm without.
  reach_margin: 0.0
  iterations: 8
  rays: 256
  pyramid_level: 1
mapping:
  interval: 5
  max_unmapped_translation: 0.0  # every 5th frame alone, as the bound was set with
  max_unmapped_rotation_degrees: 0.0
  rays: 512
  first_frame_iterations: 60
  local_iterations: 6
  global_iterations: 6
  pyramid_level: 1
  local_schedule:
    iterations: [0, 6]  # tum.yaml's local BA: the finest level only, the decoders fixed
output:
  mesh_voxel_size: 0.05
