inherit_from: replica.yaml
dataset:
  path: ../../data/Replica/office0
