# @package _global_
# Sweep scale "smoke" (CI, tests/test_sweeps.py): every job of a table sweep trains a few iterations
# and runs each protocol on one trial; checks the pipeline from training to the table, not learning.
#   python -m src.train -m --config-dir sweeps --config-name table1 scale=smoke seed=0
defaults:
  - override /logger: none
scale_name: smoke            # the sweep dir: multirun/<table>/<scale_name>/<time>/
task:
  hands: [right]
  episode_length: 20         # training episodes (and rollouts: agent.num_steps_per_env follows it)
  sequence:                  # the dynamic task's composed sequence (Table II), a few steps per stage
    grasp_steps: 5
    lift_steps: 3
    relocate_steps: 3
    release_steps: 2
    transit_steps: 3
    articulate_steps: 5
objects:
  names: [box]
train:
  iterations: 2              # per phase
  save_interval: 1
  export: false
eval:
  after_train: true
  max_references: 1          # one reference per object ...
  target_angles: [1.0]       # ... one target angle (articulate) ...
  grasp_poses: 1             # ... one target pose (grasp)
  synthesis_steps: 10        # grasp protocol: motion-synthesis steps after the 300 grasp steps
