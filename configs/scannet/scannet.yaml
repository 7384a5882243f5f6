# ScanNet with the supplement's settings: 15 tracking iterations over GPL 2, 15 local + 15
# global mapping iterations, 2048 / 4096 rays, S = 5000, sigma_d = 4 cm, lambda_KL = 1, 4 cm cells.
inherit_from: ../base.yaml
dataset:
  type: scannet
scene:
  cell_size: 0.04
loss:
  sharpness: 5000.0
  sigma: 0.04
  lambda_kl: 1.0
tracking:
  iterations: 15
  rays: 2048
  pyramid_level: 2
mapping:
  rays: 4096
  local_iterations: 15
  global_iterations: 15
  local_window: 5
  pyramid_level: 2
