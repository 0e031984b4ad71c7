# Paper Table V: the full method and its three ablations, three seeds each.
#   python -m src.train -m --config-dir sweeps --config-name table5_ablations
# Each job writes its own run dir under multirun/<time>/<overrides>/; evaluate them with
#   python -m src.evaluate checkpoint=<job dir> (same overrides).
defaults:
  - config
  - _self_

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ablation: none,no_curriculum,no_cooperation,no_art_features
      seed: 0,1,2
