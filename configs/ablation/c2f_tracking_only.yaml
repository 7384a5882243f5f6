# Ablation on the synthetic scene; the same key works on any config (slaim run CONFIG --set ...).
inherit_from: ../synthetic.yaml
mapping:
  pyramid_level: 0
