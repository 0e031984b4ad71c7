# Paper Table II: dynamic grasping and articulation (the composed sequence: grasp, lift, relocate,
# release, transit, articulate), ArtiGrasp and D-Grasp, three seeds each. Every job trains the
# unified policy (task=dynamic) and runs the dynamic protocol: <job dir>/metrics.json.
#   python -m src.train -m --config-dir sweeps --config-name table2 [scale=smoke|cpu|paper]
#   python -m src.tables multirun/table2/<scale> --out multirun/table2/<scale>/tables
defaults:
  - config
  - model: artigrasp         # sweeps/model/: the method with its curriculum
  - scale: cpu               # conf/scale/: smoke | cpu | paper
  - _self_
  - override task: dynamic

eval:
  protocols: [dynamic]

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/table2/${scale_name}/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      model: artigrasp,dgrasp
      seed: 0,1,2
