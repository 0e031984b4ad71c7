# @package _global_
# Target tracking at CPU scale (phase-1 articulate, right hand, procedural box, fixed base):
# 500 PPO iterations of 4 worker processes x 100 steps = 2x10^5 transitions (45 minutes for three
# seeds side by side on 2 cores). The learn_box settings plus what kept the policy on the lid in
# the ablation of docs/results.md ("Tracking the target"); each option is in docs/differences.md:
# - the policy drives the opening push alone (hand.action_groups=[wrist_translation_x] in the part's
#   opening frame, +x opens the lid); fingers, wrist rotation and the other two wrist dims hold the
#   reference grasp (driven, their means drift though nothing rewards them);
# - the push is capped at 2 action units (10 mm), the scripted controller's clip: a learned
#   first-step jab of 3-6 units flicks the light lid off the fingertip for the rest of the episode;
# - angle_progress (tanh(err / 0.5) x angle rate) pays at once for moving the lid toward its
#   target, with gamma 0.95: the integrating lid's credit otherwise arrives a second later;
# - a hinge stop at 1.6 rad (just past vertical): the box lid cannot flip open to pi, where no push
#   brings it back (evaluate with objects.hinge_stop=null for the paper's box);
# - a new target every 100 steps (task.retarget_steps): three per episode, so the lid is often
#   above its target; with one target per episode the policy pushed at the cap all episode;
# - four envs per update: four targets per PPO batch instead of one.
# Evaluate on the held-out reference, on the paper's box:
#   python -m src.evaluate checkpoint=<run> protocol=articulate objects.reference_split=test objects.hinge_stop=null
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
  retarget_steps: 100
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
  iterations: 500
  save_interval: 50
  action_std:
    wrist_translation: 0.5
    wrist_rotation: 1.0      # held: a wide std keeps their drifting means from using PPO's clip range
    fingers: 1.0
eval:
  after_train: false
