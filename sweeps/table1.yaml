# Paper Table I, learned rows: ArtiGrasp and D-Grasp, three seeds each. Every job trains the
# unified policy (task=dynamic: grasp and articulation references mixed, one per episode), then
# runs the grasp and the articulation protocols on its final policies:
#   <job dir>/eval_grasp/metrics.json and <job dir>/eval_articulate/metrics.json.
#   python -m src.train -m --config-dir sweeps --config-name table1 [scale=smoke|cpu|paper]
# The PD+IK and scripted rows have no policy to train: sweeps/table1_pd_ik.yaml,
# sweeps/table1_scripted.yaml. Then
#   python -m src.tables multirun/table1/<scale> --out multirun/table1/<scale>/tables
# Add eval.protocols=[grasp,articulate,dynamic] to get Table II from the same runs.
defaults:
  - config
  - model: artigrasp         # sweeps/model/: the method with its curriculum
  - scale: cpu               # conf/scale/: smoke | cpu | paper
  - _self_
  - override task: dynamic

eval:
  protocols: [grasp, articulate]

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/table1/${scale_name}/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      model: artigrasp,dgrasp
      seed: 0,1,2
