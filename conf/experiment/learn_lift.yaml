# @package _global_
# Grasp and lift at CPU scale (one env, ~15 min per seed): phase-1 grasp, right hand, the box and
# the laptop; the grasp protocol (300 grasp steps, then 300 of motion synthesis with a free base).
# The learn_box settings (residuals on the reference pose) with quiet exploration: a zero residual
# already holds the reference grasp, which motion synthesis carries (method=scripted's Suc.G), so
# the policy learns corrections around it rather than searching the whole 51-dim space.
# Then a lift-under-load phase (phase1_lift, 500 iterations): free base, and training episodes of
# the protocol's 300 grasp + 300 synthesis steps, so the fingers the policy keeps during synthesis
# are trained under the object's weight (the paper trains the grasp stage only, on a fixed base,
# and one seed of ours dropped the laptop in synthesis after it).
# Evaluate on the held-out references:
#   python -m src.evaluate checkpoint=<run> protocol=grasp objects.reference_split=test
defaults:
  - learn_box
  - override /task: grasp
  - _self_

curriculum:
  name: learn_lift
  phases:
    - name: phase1
    - name: phase1_lift
      fix_base: false
      init_from_previous: true   # the phase-1 policy, its std and optimiser state
      overrides:
        task:
          episode_length: 600    # task.grasp_steps (300) + 300 of motion synthesis, as evaluated
        train:
          iterations: 500
objects:
  names: [box, laptop]
agent:
  actor:
    distribution_cfg:
      std_range: [0.02, 10.0]
train:
  iterations: 1000
  save_interval: 250
  action_std:
    wrist_translation: 0.1
    wrist_rotation: 0.05
    fingers: 0.05
eval:
  after_train: false
