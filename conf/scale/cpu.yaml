# @package _global_
# Sweep scale "cpu" (a laptop): the quickstart's CPU-scale settings (experiment=quickstart: right
# hand, the procedural box, 300 PPO iterations of 100 steps per phase, conf/experiment/learn_box.yaml
# says why each setting departs from the paper's), then the full protocols on the box with 10
# target poses per grasp reference instead of 30.
defaults:
  - override /experiment: quickstart
  - override /logger: none
scale_name: cpu
train:
  export: false
eval:
  after_train: true
  grasp_poses: 10
