# A tiny synthetic run for CI: 80x60 frames, 12 of them, few rays and iterations.
inherit_from: synthetic.yaml
synthetic:
  width: 80
  height: 60
  frames: 12
field:
  log2_table_size: 14
# The band march and no final steps, which the suite's bounds were set with: half the time of
# the demo's whole-ray march at these sizes.
render:
  depth_band: 0.25
  depth_band_behind: 0.0
  cone_angle: 0.0
  guided_samples: 0
  occupancy_update_interval: 0
tracking:
  iterations: 8
  rays: 256
mapping:
  keyframe_interval: 4
  interval: 4
  rays: 512
  first_frame_iterations: 60
  local_iterations: 6
  global_iterations: 6
  final_global_steps: 0
output:
  mesh_voxel_size: 0.08
