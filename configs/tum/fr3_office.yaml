inherit_from: tum.yaml
dataset:
  path: ../../data/TUM/rgbd_dataset_freiburg3_long_office_household
