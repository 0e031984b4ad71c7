# Training entry point: python -m src.train [group=option ...] [key=value ...]
# Every run writes into Hydra's run dir: .hydra/ (resolved config), checkpoints/, metrics.json,
# train.log, git.json. Re-running with the same hydra.run.dir resumes from the last checkpoint.
defaults:
  - /schema/train@train       # the sections' schemas (src/config/schema.py)
  - /schema/faults@faults
  - /schema/eval@eval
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

train:
  iterations: 1000          # PPO iterations per phase (one rollout of agent.num_steps_per_env steps each)
  save_interval: 50         # checkpoint every N iterations (and at the end)
  log_interval: 1           # console line every N iterations
  resume: true              # continue from the last complete checkpoint in this run dir
  init_from: null           # a phase-1 run dir (or checkpoint dir) to initialise phase 2 from
  export: true              # write TorchScript/ONNX policies at the end of each phase
  torch_threads: 1          # torch intra-op threads (null: torch's default)
  actor_output_gain: 0.01   # scale of the actor's last layer at init (null: rsl-rl's default init)

faults:                     # per-env checks for an exploded simulation: the env fails (info["fail"]),
  joint_limit_margin: 0.5   # the trainer resets it alone and counts it (faults/resets in the logs):
  workspace_radius: 1.5     # a joint this far (rad or m) past its limit, or the object this far (m) from its start

eval:
  after_train: false        # run the task's evaluation protocol on the final policies
  protocols: null           # after_train: these protocols (e.g. [grasp,articulate]; null: the task's)
  target_angles: [0.5, 0.75, 1.0, 1.25, 1.5]
  max_references: null      # cap references per object (null: all)
  stochastic: false         # false: the policy's mean action (paper protocol); true: sample from it

hydra:
  run:
    dir: outputs/${task.name}/${curriculum.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
