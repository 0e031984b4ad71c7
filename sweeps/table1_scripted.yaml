# Paper Table I, a row the paper does not have: the scripted controller (method=scripted,
# src/eval/scripted.py), no learned policy but a law on the policy's own observation and residual
# action, so no training: what a policy can reach in this action space. The grasp and the
# articulation protocols (free base, as the paper's table) on the same objects and references as
# sweeps/table1.yaml, into the same sweep tree.
#   python -m src.evaluate -m --config-dir sweeps --config-name table1_scripted [scale=smoke|cpu|paper]
defaults:
  - evaluate
  - scale: cpu               # conf/scale/: smoke | cpu | paper
  - _self_
  - override method: scripted
  - override task: dynamic   # as the learned rows: each protocol's episode from conf/task/<protocol>.yaml

eval:
  fix_base: false

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/table1/${scale_name}/scripted_${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      protocol: grasp,articulate
