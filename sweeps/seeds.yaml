# The default training run over five seeds (spread of every reported number).
#   python -m src.train -m --config-dir sweeps --config-name seeds [overrides]
defaults:
  - config
  - _self_

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      seed: 0,1,2,3,4
