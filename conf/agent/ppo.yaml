# rsl-rl 5.5 PPO, one actor-critic per hand (paper Table III / official code).
defaults:
  - /schema/agent@_here_
  - _self_

num_steps_per_env: ${task.episode_length}   # one episode per rollout, as in the official code
obs_groups:
  actor: [policy]
  critic: [policy]
algorithm:
  class_name: PPO
  learning_rate: 5.0e-4
  schedule: adaptive
  desired_kl: 0.01
  num_learning_epochs: 4
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.996
  lam: 0.95
  value_loss_coef: 0.5
  entropy_coef: 0.0
  max_grad_norm: 0.5
  use_clipped_value_loss: true
actor:
  class_name: MLPModel
  hidden_dims: [128, 128]
  activation: lrelu
  obs_normalization: true    # the official code used none; rsl-rl's running normaliser helps here
  distribution_cfg:
    class_name: GaussianDistribution
    init_std: 1.0
    std_type: scalar
    std_range: [0.2, 10.0]   # std floored at 0.2 as in the official code
critic:
  class_name: MLPModel
  hidden_dims: [128, 128]
  activation: lrelu
  obs_normalization: true
