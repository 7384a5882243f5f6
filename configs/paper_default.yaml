# The paper's default settings (Sec. 3.5): N_t = 1024, N_m = 2048, 12 tracking and 30 mapping iterations.
inherit_from: base.yaml
