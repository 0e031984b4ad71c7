# @package _global_
# The README's main job (a few minutes on a laptop CPU): the learn_box settings for 300 iterations
# (30k control steps), then the articulation protocol on the box; prints Suc.A / AAE / SD.
# Two worker envs of 50 steps each per update (the same 100 transitions per update as one env of
# 100): on two cores they step side by side while the learner waits on both (docs/results.md,
# "Throughput"). sim.num_envs=1 agent.num_steps_per_env=100 is the one-env run; its numbers are
# in docs/results.md too.
defaults:
  - learn_box
  - _self_

sim:
  num_envs: 2                # worker processes (src.envs.parallel)
  compile_after_steps: 100   # its envs live 15k steps: compile early (from the cache, about a second)
agent:
  num_steps_per_env: 50
train:
  iterations: 300
  save_interval: 100
