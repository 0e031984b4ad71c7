# Training entry point: python -m src.train [group=option ...] [key=value ...]
# Every run writes into Hydra's run dir: .hydra/ (resolved config), checkpoints/, metrics.json,
# train.log, git.json. Re-running with the same hydra.run.dir resumes from the last checkpoint.
defaults:
  - /schema/train@train       # the sections' schemas (src/config/schema.py)
  - /schema/faults@faults
  - /schema/eval@eval
  - /schema/references@references
  - task: articulate        # articulate (grasp, dynamic: later)
  - curriculum: phase1      # phase1 | phase2 | full | none
  - method: artigrasp       # artigrasp | dgrasp
  - ablation: null          # Table V rows: none (the full method) | no_curriculum | no_cooperation | no_art_features
  - hand: open              # open (shipped)
  - objects: procedural     # procedural (shipped)
  - sim: cpu                # cpu | gpu
  - agent: ppo              # rsl-rl PPO settings, one learner per hand
  - reward: paper           # weights of paper eq. 2-8
  - logger: tensorboard     # none | tensorboard | wandb (offline unless configured)
  - _self_
  - experiment: null        # @package _global_ presets: smoke, quickstart, ...

seed: 0

# train, references, faults and eval: their schemas' defaults (src/config/schema.py, docs/reference/configuration.md)

hydra:
  run:
    dir: outputs/${task.name}/${curriculum.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
