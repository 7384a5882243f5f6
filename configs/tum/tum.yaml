# TUM RGB-D with the supplement's settings: 15 tracking iterations over GPL 2, 15 local + 15
# global mapping iterations, 2048 rays, S = 10000, sigma_d = 2 cm, lambda_KL = 10, 2 cm cells.
inherit_from: ../base.yaml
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
mapping:
  rays: 2048
  local_iterations: 15
  global_iterations: 15
  local_window: 5
  pyramid_level: 2
