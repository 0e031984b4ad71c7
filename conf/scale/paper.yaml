# @package _global_
# Sweep scale "paper": the paper's settings (conf/agent/ppo.yaml: 300-step rollouts, adaptive-KL
# PPO) on the GPU backend with 1400 sub-scenes, both hands, every object of `objects`, 5000 PPO
# iterations per phase (the official phase-1 runs stopped at 4300-6600), and the full protocols
# (SPEC §10: 30 target poses per grasp reference, 5 target angles per articulation reference).
# Needs a CUDA GPU (docs/gpu.md).
defaults:
  - override /sim: gpu
scale_name: paper
sim:
  num_envs: 1400
task:
  hands: [right, left]
train:
  iterations: 5000
  save_interval: 250
eval:
  after_train: true
