# Evaluation entry point: python -m src.evaluate checkpoint=<run dir | phase dir | checkpoint dir>
# The task/objects/hand/method groups must match the ones the checkpoint was trained with.
defaults:
  - config
  - _self_

checkpoint: null
eval:
  fix_base: true             # articulation with a fixed base (phase-1 setting); false: free base

hydra:
  run:
    dir: outputs/eval/${task.name}/${now:%Y-%m-%d_%H-%M-%S}
