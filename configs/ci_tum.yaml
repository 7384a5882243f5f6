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
  iterations: 8
  rays: 256
  pyramid_level: 1
mapping:
  interval: 5
  rays: 512
  first_frame_iterations: 60
  local_iterations: 6
  global_iterations: 6
  pyramid_level: 1
output:
  mesh_voxel_size: 0.05
