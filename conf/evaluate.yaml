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
eval:
  fix_base: null             # null: the setting of the checkpoint's phase (phase 1 fixed, phase 2 free)
  use_run_config: true       # take the env and policy settings from the run's .hydra/config.yaml
  save_motions: false        # one motion file per trial under <run dir>/motions/ (src/eval/motion.py)
  grasp_poses: 30            # target 6-DoF poses per grasp reference (SPEC §10)
  synthesis_steps: 300       # grasp protocol: motion-synthesis steps after task.grasp_steps (null: the task's episode_length)

hydra:
  run:
    dir: outputs/eval/${task.name}/${now:%Y-%m-%d_%H-%M-%S}
