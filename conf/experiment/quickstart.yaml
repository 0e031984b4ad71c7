# @package _global_
# The README's main job (a few minutes on a laptop CPU): the learn_box settings for 300 iterations
# (30k control steps), then the articulation protocol on the box; prints Suc.A / AAE / SD.
# Two envs of 50 steps each per update (the same 100 transitions per update as one env of 100):
# one in a worker process, one in the learner's own process (sim.env_in_parent), stepping side by
# side on two cores (docs/results.md, "Throughput"). sim.num_envs=1 agent.num_steps_per_env=100 is
# the one-env run; its numbers are in docs/results.md too.
defaults:
  - learn_box
  - _self_

sim:
  num_envs: 2                # one worker process + one env in this process (src.envs.parallel)
  compile_after_steps: 100   # its envs live 15k steps: compile early (from the cache, about a second)
agent:
  num_steps_per_env: 50
train:
  iterations: 300
  save_interval: 100
