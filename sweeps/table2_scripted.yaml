# Paper Table II, a row the paper does not have: the scripted controller (method=scripted,
# src/eval/scripted.py) through the composed sequence, with no training (the upper bound of what a
# policy reaches in this action space). The dynamic protocol on the same objects and references as
# sweeps/table2.yaml, into the same sweep tree.
#   python -m src.evaluate -m --config-dir sweeps --config-name table2_scripted [scale=smoke|cpu|paper]
defaults:
  - evaluate
  - scale: cpu               # conf/scale/: smoke | cpu | paper
  - _self_
  - override method: scripted
  - override task: dynamic

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/table2/${scale_name}/scripted_${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      protocol: dynamic
