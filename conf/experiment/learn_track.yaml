# @package _global_
# Target tracking at CPU scale (one env, ~30 min): phase-1 articulate, right hand, procedural box,
# fixed base. The learn_box settings plus what makes the target learnable at ~3x10^5 transitions
# (docs/differences.md; the ablation in docs/results.md, "Learning to track the target"):
# - the wrist push acts in the part's opening frame (hand.wrist_action_frame=opening): +x opens
#   the lid for every reference, so "push by ff + k (target - angle)" is one weight per feature;
# - the push is integrated (hand.wrist_action_mode=integrated): each action adds 0.1x itself to a
#   held push, so exploration noise random-walks the push (as the paper's residuals on the current
#   joints do) instead of averaging out on the integrating lid, and tracking is an integral law;
# - a new target every 100 steps (task.retarget_steps): three targets per episode;
# - exploration where it matters: std 0.5 on the wrist push, 0.05 on wrist rotation and fingers
#   (on a reference-pose residual their noise only moves the grip);
# - the angle term weighted 3.0 and a precision bonus within ~0.1 rad of the target: the imitation
#   terms are free with residuals on the reference pose and would otherwise dominate the return.
# Evaluate on the held-out references:
#   python -m src.evaluate checkpoint=<run> protocol=articulate objects.reference_split=test
defaults:
  - learn_box
  - _self_

hand:
  wrist_action_frame: opening
  wrist_action_mode:
    mode: integrated
    limit: 2.5               # action units (12.5 mm): a 4-unit push flips the box lid past vertical, where
                             # gravity holds it open and the fingers cannot pull it back
task:
  retarget_steps: 100
  reward_weights:
    angle_error: 3.0
    angle_precision: 2.0
agent:
  actor:
    distribution_cfg:
      std_range: [0.02, 10.0]
train:
  iterations: 3000
  save_interval: 250
  action_std:
    wrist_translation: 0.5
    wrist_rotation: 0.05
    fingers: 0.05
eval:
  after_train: false
