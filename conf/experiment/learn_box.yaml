# @package _global_
# CPU-scale learning run (one env): phase-1 articulate, right hand, procedural box.
# The paper's scale (1400 envs x 300 steps = 420k transitions per update) is out of reach of one
# CPU core (~250 steps/s). With 100-transition updates the paper's settings do not learn: returns
# near -500 at gamma 0.996 swamp the untrained critic, and the adaptive-KL schedule drives the
# learning rate to its 1e-5 floor on such small, noisy batches, and value clipping at 0.2 per update
# keeps the critic from ever catching up with returns of that size. This preset changes exactly
# those: shorter horizon, a fixed learning rate, unclipped value loss, 100-step rollouts (episodes
# stay 300 steps).
task:
  hands: [right]
objects:
  names: [box]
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
      init_std: 0.5
train:
  iterations: 3000
  save_interval: 250
eval:
  after_train: true
