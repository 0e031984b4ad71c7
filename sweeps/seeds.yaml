# The spread over seeds of one configuration: by default the articulation task (phase 1) and its
# protocol, five seeds (docs/results.md reports this spread at CPU scale).
#   python -m src.train -m --config-dir sweeps --config-name seeds [scale=smoke|cpu|paper] [overrides]
#   python -m src.tables multirun/seeds/<scale> --out multirun/seeds/<scale>/tables
defaults:
  - config
  - scale: cpu               # conf/scale/: smoke | cpu | paper
  - _self_

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/seeds/${scale_name}/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      seed: 0,1,2,3,4
