# @package _global_
# The README's main job (a few minutes on a laptop CPU): the learn_box settings for 300 iterations
# (30k control steps), then the articulation protocol on the box; prints Suc.A / AAE / SD.
defaults:
  - learn_box
  - _self_

train:
  iterations: 300
  save_interval: 100
