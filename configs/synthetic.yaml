# The built-in synthetic room (rendered in memory; `slaim run` with no arguments uses it).
# Room [-2, 2] x [-1.5, 1.5] x [0, 2.6] m; 1 cm cells like Replica (noise-free depth).
inherit_from: base.yaml
dataset:
  type: synthetic
  path: .                    # unused: frames are rendered in memory
synthetic:
  width: 160
  height: 120
  frames: 40
  depth_noise: 0
  hole_fraction: 0
scene:
  box_min: [-2.1, -1.6, -0.1]
  box_max: [2.1, 1.6, 2.7]
  cell_size: 0.02
loss:
  sigma: 0.02
  lambda_kl: 1.0
# The whole ray through a density-driven occupancy grid, as tum.yaml marches (the band march,
# render.depth_band 0.25, leaves the free space untrained: its views are fog), and 30 global BA
# steps after the last frame, since 40 frames mapped every 5th give the map too little training
# for its views; see the README's Views.
render:
  grid_resolution: 64
  depth_band: 0.0
  depth_band_behind: 0.25
  cone_angle: 0.004
  guided_samples: 32
  occupancy_update_interval: 5
tracking:
  iterations: 12
  rays: 512
  pyramid_level: 1
mapping:
  interval: 5
  rays: 1024
  first_frame_iterations: 100
  local_iterations: 10
  global_iterations: 10
  pyramid_level: 1
  final_global_steps: 30
output:
  mesh_voxel_size: 0.04
