inherit_from: scannet.yaml
dataset:
  path: ../../data/ScanNet/scans/scene0059_00
