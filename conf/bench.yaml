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

hydra:
  run:
    dir: outputs/bench/${now:%Y-%m-%d_%H-%M-%S}
