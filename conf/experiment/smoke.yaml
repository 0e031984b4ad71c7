# @package _global_
# A few iterations on one object with short rollouts: checks the pipeline, not learning.
defaults:
  - override /logger: none
task:
  hands: [right]
  episode_length: 20
objects:
  names: [box]
train:
  iterations: 2
  save_interval: 1
  export: false
