# Evaluation entry point: python -m src.evaluate checkpoint=<run dir | phase dir | checkpoint dir>
# Task, hand, objects, method, reward and agent settings are read from the training run (eval.use_run_config).
defaults:
  - config
  - _self_

checkpoint: null
eval:
  fix_base: true             # articulation with a fixed base (phase-1 setting); false: free base
  use_run_config: true       # take task/hand/objects/method/reward/agent from the run's .hydra/config.yaml

hydra:
  run:
    dir: outputs/eval/${task.name}/${now:%Y-%m-%d_%H-%M-%S}
