# @package _global_
# Target tracking at CPU scale (one env, ~30 min): phase-1 articulate, right hand, procedural box,
# fixed base. The learn_box settings plus what makes the target learnable at ~3x10^5 transitions
# (docs/differences.md, "Learning at CPU scale"):
# - the wrist push acts in the part's opening frame (hand.wrist_action_frame=opening): +x opens
#   the lid for every reference, so "push by ff + k (target - angle)" is one weight per feature;
# - a new target every 100 steps (task.retarget_steps): each 100-step update sees a fresh target
#   instead of one per three updates;
# - the angle term weighted 3.0 (paper 1.5 of ours): the imitation terms are free with residuals
#   on the reference pose and would otherwise dominate the return.
# Evaluate on the held-out references:
#   python -m src.evaluate checkpoint=<run> protocol=articulate objects.reference_split=test
defaults:
  - learn_box
  - _self_

hand:
  wrist_action_frame: opening
task:
  retarget_steps: 100
reward:
  weights:
    angle_error: 3.0
train:
  iterations: 3000
  save_interval: 250
eval:
  after_train: false
