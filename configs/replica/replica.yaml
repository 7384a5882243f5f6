# Replica (NICE-SLAM's rendering) with the supplement's settings: 10 tracking iterations over
# GPL 1, 20 global-only mapping iterations over GPL 1, 4096 rays, S = 10000, sigma_d = 1 cm,
# lambda_KL = 1, 1 cm cells.
inherit_from: ../base.yaml
dataset:
  type: replica
scene:
  cell_size: 0.01
loss:
  sharpness: 10000.0
  sigma: 0.01
  lambda_kl: 1.0
tracking:
  iterations: 10
  rays: 4096
  pyramid_level: 1
mapping:
  rays: 4096
  local_iterations: 0
  global_iterations: 20
  pyramid_level: 1
