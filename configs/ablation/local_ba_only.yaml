# Ablation on the synthetic scene; the same key works on any config (slaim run CONFIG --set ...).
# No global BA at all, so none after the last frame either.
inherit_from: ../synthetic.yaml
mapping:
  global_iterations: 0
  final_global_steps: 0
