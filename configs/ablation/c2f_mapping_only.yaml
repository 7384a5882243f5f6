# Ablation on the synthetic scene; the same key works on any config (slaim run CONFIG --set ...).
inherit_from: ../synthetic.yaml
tracking:
  pyramid_level: 0
