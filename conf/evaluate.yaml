# Evaluation entry point (docs/evaluation.md):
#   python -m src.evaluate checkpoint=<run dir | phase dir | checkpoint dir> [protocol=grasp|articulate|dynamic]
#   python -m src.evaluate method=pd_ik            # the PD+IK baseline, no checkpoint
#   python -m src.evaluate score=<motion file or folder>
# Task, hand, objects, method, reward, agent, seed and ablation come from the training run's
# .hydra/config.yaml (eval.use_run_config), except keys set on the command line, which always win.
defaults:
  - config
  - _self_

checkpoint: null             # a training run dir (its last complete phase), phase dir or checkpoint dir
protocol: null               # grasp | articulate | dynamic; null: the run's task
score: null                  # a motion file or folder of them: score these instead of simulating

hydra:
  run:
    dir: outputs/eval/${task.name}/${now:%Y-%m-%d_%H-%M-%S}
