# @package _global_
# CPU-scale learning run (one env): phase-1 articulate, right hand, procedural box.
# The paper's scale (1400 envs x 300 steps per update) is out of reach of one CPU core, so this
# run updates more often (100-step rollouts, still 300-step episodes) and explores less
# (init std 0.3, the official floor being 0.2) to learn within ~half an hour.
task:
  hands: [right]
objects:
  names: [box]
agent:
  num_steps_per_env: 100
  actor:
    distribution_cfg:
      init_std: 0.3
train:
  iterations: 1500
  save_interval: 100
eval:
  after_train: true
