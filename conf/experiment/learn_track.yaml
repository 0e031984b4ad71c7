# @package _global_
# Target tracking at CPU scale (phase-1 articulate, right hand, procedural box, fixed base):
# 750 PPO iterations of 4 worker processes x 100 steps = 3x10^5 transitions, about 40 minutes on
# 2 cores. The learn_box settings plus what made the target learnable in the ablation of
# docs/results.md ("Learning to track the target"); each option is in docs/differences.md:
# - the policy drives the opening push alone (hand.action_groups=[wrist_translation_x] in the part's
#   opening frame, +x opens the lid); fingers, wrist rotation and the other two wrist dims hold the
#   reference grasp. Driven, their means random-walk until the fingertip slides off the lid;
# - the push is capped at 2 action units (10 mm), the scripted controller's clip: a learned
#   first-step jab of 3-6 units flicks the light lid off the fingertip for the rest of the episode;
# - angle_progress (tanh(err / 0.5) x angle rate) pays at once for moving the lid toward its
#   target, with gamma 0.95: the integrating lid's credit otherwise arrives a second later;
# - a hinge stop at 1.6 rad (just past vertical): the box lid cannot flip open to pi, where no push
#   brings it back (evaluate with objects.hinge_stop=null for the paper's box);
# - four envs per update: four targets per PPO batch instead of one.
# Evaluate on the held-out references:
#   python -m src.evaluate checkpoint=<run> protocol=articulate objects.reference_split=test
defaults:
  - learn_box
  - _self_

sim:
  num_envs: 4                # worker processes (src.envs.parallel)
objects:
  hinge_stop: 1.6
hand:
  wrist_action_frame: opening
  action_groups: [wrist_translation_x]
  wrist_action_mode:
    mode: absolute
    limit: 2.0
task:
  reward_weights:
    angle_error: 3.0
    angle_precision: 2.0
    angle_progress: 5.0
reward:
  progress_width: 0.5
agent:
  algorithm:
    gamma: 0.95
  actor:
    distribution_cfg:
      std_range: [0.02, 10.0]
train:
  iterations: 750
  save_interval: 50
  action_std:
    wrist_translation: 0.5
    wrist_rotation: 1.0      # held: a wide std keeps their drifting means from using PPO's clip range
    fingers: 1.0
eval:
  after_train: false
