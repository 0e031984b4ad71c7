# @package _global_
# CPU-scale learning run (one env, ~10 minutes): phase-1 articulate, right hand, procedural box.
#
# The paper's scale (1400 envs x 300 steps = 420k transitions per update) is out of reach of one
# CPU core (~250 steps/s). At 100 transitions per update the paper's settings did not learn in our
# runs (docs/results.md): returns near -500 at gamma 0.996 swamp the untrained critic, value
# clipping at 0.2 per update keeps it from catching up, the adaptive-KL schedule drives the
# learning rate to its 1e-5 floor on such noisy batches, and with residuals on the current joints
# the policy must first learn the feedback law that holds the reference pose. This preset changes
# exactly those: shorter horizon, fixed learning rate, unclipped value loss, residuals on the
# reference pose, a wrist-translation scale of 5 mm per unit; 100-step rollouts (episodes stay 300).
task:
  hands: [right]
objects:
  names: [box]
hand:
  residual_base: reference
  action_scales:
    wrist_translation: 0.005
agent:
  num_steps_per_env: 100
  algorithm:
    gamma: 0.99
    schedule: fixed
    learning_rate: 3.0e-4
    num_mini_batches: 2
    use_clipped_value_loss: false
  actor:
    distribution_cfg:
      init_std: 0.25           # near the official floor of 0.2: steadier than 0.5 in our runs
train:
  iterations: 1000
  save_interval: 100
eval:
  after_train: true
