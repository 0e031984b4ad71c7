# @package _global_
# Minutes on a laptop CPU: phase-1 articulate, right hand, the procedural box, then evaluation.
task:
  hands: [right]
objects:
  names: [box]
train:
  iterations: 40
  save_interval: 10
eval:
  after_train: true
