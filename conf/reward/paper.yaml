# r = r_im + r_task (paper eq. 2-8, Table III): signed terms x positive weights, each logged. The
# weights are each task's map, task.reward_weights (the paper's: PAPER_REWARD_WEIGHTS in
# src/config/schema.py); the term parameters below are RewardConfig's defaults.
defaults:
  - /schema/reward@_here_
  - _self_
