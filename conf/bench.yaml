# Benchmark entry point: python -m src.bench [bench.steps=...] [sim=gpu sim.num_envs=...]
defaults:
  - config
  - /schema/bench@bench
  - _self_

bench:
  object: box
  hands: [right]             # null: task.hands
  fix_base: true             # phase-1 setting
  # env: our env vs raw PhysX of the same trajectory; physx: PhysX substeps alone, hands holding
  # still (in-process envs only); inference: + the actors' forward pass; train: whole PPO
  # iterations (rollout, returns, updates). Any subset, in this order. The scene build is always timed.
  measure: [env, physx, inference, train]
  steps: 300                 # control steps per repeat (env) and in total (inference)
  repeats: 3
  rollout_steps: 100         # train: steps per env per PPO iteration (agent.num_steps_per_env)
  train_iterations: 3        # train: timed iterations, after one warm-up iteration
  csv: null                  # also append to this CSV (e.g. bench.csv at the repo root)
  # e.g. [1,2,4]: one row per sim.num_envs value (on CPU: worker processes), instead of one row
  # at sim.num_envs. For K workers raw_steps_per_s = steps / (sum of worker PhysX seconds / K).
  scaling: null

hydra:
  run:
    dir: outputs/bench/${now:%Y-%m-%d_%H-%M-%S}
