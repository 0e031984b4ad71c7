# Paper Table V: the full method and its three ablations (conf/ablation/), three seeds each. Every
# job trains the unified policy (task=dynamic) with the ablation's curriculum and features, then
# runs the grasp and the articulation protocols (<job dir>/eval_<protocol>/metrics.json).
#   python -m src.train -m --config-dir sweeps --config-name table5_ablations [scale=smoke|cpu|paper]
#   python -m src.tables multirun/table5/<scale> --out multirun/table5/<scale>/tables
defaults:
  - config
  - scale: cpu               # conf/scale/: smoke | cpu | paper
  - _self_
  - override task: dynamic

eval:
  protocols: [grasp, articulate]

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/table5/${scale_name}/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      ablation: none,no_curriculum,no_cooperation,no_art_features
      seed: 0,1,2
