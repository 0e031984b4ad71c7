# Benchmark entry point: python -m src.bench [bench.steps=...] [sim=gpu sim.num_envs=...]
defaults:
  - config
  - _self_

bench:
  object: box
  hands: [right]             # null: task.hands
  fix_base: true             # phase-1 setting
  steps: 300                 # control steps per repeat
  repeats: 3
  csv: null                  # also append to this CSV (e.g. bench.csv at the repo root)
  # e.g. [1,2,4]: one row per sim.num_envs value (on CPU: worker processes), instead of one row
  # at sim.num_envs. For K workers raw_steps_per_s = steps / (sum of worker PhysX seconds / K).
  scaling: null

hydra:
  run:
    dir: outputs/bench/${now:%Y-%m-%d_%H-%M-%S}
