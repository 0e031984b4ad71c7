# @package _global_
# Target tracking at CPU scale (phase-1 articulate, right hand, procedural box, fixed base):
# 1000 + 250 PPO iterations of 4 worker processes x 100 steps = 5x10^5 transitions (about 35
# minutes alone on 2 cores; train.iterations sets phase 1's, the second phase's is in its
# overrides). The learn_box settings plus what made the policy track in the ablation of
# docs/results.md ("Tracking the target"); each option is in docs/differences.md:
# - the policy drives the opening push alone (hand.action_groups=[wrist_translation_x] in the part's
#   opening frame, +x opens the lid); fingers, wrist rotation and the other two wrist dims hold the
#   reference grasp, and the actor's outputs there stay fixed;
# - the push is squashed to 3 tanh(a / 3) action units (at most 15 mm, the scripted controller's
#   cap): a learned first-step jab of 3-6 units flicked the light lid off the fingertip, and a
#   hard clip at 2 left the policy pushing beyond it, where its samples carry no signal, and too
#   slow to reach 1.5 rad in an episode;
# - training targets from 0.1 rad (task.target_angle_range, the box's own range is [0.5, 1.5]):
#   the lid is then near or above its target from the first steps, where the push must depend on
#   the target; from 0.5 the lid was below every target for the first second of each episode;
# - angle_progress (tanh(err / 0.5) x angle rate) pays at once for moving the lid toward its
#   target, with gamma 0.95: the integrating lid's credit otherwise arrives a second later;
# - a hinge stop at 1.6 rad (just past vertical) for the first 1000 iterations: the box lid cannot
#   flip open to pi, where no push brings it back; then 250 iterations on the paper's box (no stop,
#   phase1_no_stop), where passing vertical costs the rest of the episode: the policy learns to brake
#   before 1.5 rad, which the stop had taken off its hands;
# - a new target every 100 steps (task.retarget_steps): three per episode;
# - four envs per update, their episodes staggered (train.stagger_episodes): each batch holds four
#   targets and every third of the episode.
# Evaluate on the held-out reference (the run's last phase: the paper's box, no stop):
#   python -m src.evaluate checkpoint=<run> protocol=articulate objects.reference_split=test
defaults:
  - learn_box
  - _self_

curriculum:
  name: learn_track
  phases:
    - name: phase1
    - name: phase1_no_stop
      init_from_previous: true   # the phase-1 policy, its std and optimiser state
      overrides:
        objects:
          hinge_stop: null
        train:
          iterations: 250
        agent:
          algorithm:
            learning_rate: 1.0e-4  # a third of phase 1's: at 3e-4 seed 0's bias swung by 0.04 rad in 50 iterations

sim:
  num_envs: 4                # worker processes (src.envs.parallel)
objects:
  hinge_stop: 1.6
  per_object_range: false    # train on task.target_angle_range below, not the box's [0.5, 1.5]
hand:
  wrist_action_frame: opening
  action_groups: [wrist_translation_x]
  wrist_action_mode:
    mode: absolute
    limit: 3.0
    cap: tanh
task:
  target_angle_range: [0.1, 1.5]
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
  iterations: 1000
  save_interval: 50
  stagger_episodes: true
  action_std:
    wrist_translation: 0.5
    wrist_rotation: 1.0      # held groups: the runner keeps their std (and a zero mean) fixed
    fingers: 1.0
eval:
  after_train: false
