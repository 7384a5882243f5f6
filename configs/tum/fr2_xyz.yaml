inherit_from: tum.yaml
dataset:
  path: ../../data/TUM/rgbd_dataset_freiburg2_xyz
