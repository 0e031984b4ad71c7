# Paper Table I, the PD+IK row: no policy (zero residuals on the reference pose), so no training:
# the grasp and the articulation protocols (free base, as the paper's table) on the same objects
# and references as sweeps/table1.yaml, into the same sweep tree.
#   python -m src.evaluate -m --config-dir sweeps --config-name table1_pd_ik [scale=smoke|cpu|paper]
defaults:
  - evaluate
  - scale: cpu               # conf/scale/: smoke | cpu | paper
  - _self_
  - override method: pd_ik
  - override task: dynamic   # as the learned rows: each protocol's episode from conf/task/<protocol>.yaml

eval:
  fix_base: false

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/table1/${scale_name}/pd_ik_${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      protocol: grasp,articulate
