# Benchmark entry point: python -m src.bench [bench.steps=...] [sim=gpu sim.num_envs=...]
defaults:
  - config
  - /schema/bench@bench
  - _self_

# bench: BenchSettings in src/config/schema.py (bench.measure, bench.steps, bench.scaling, ...)

hydra:
  run:
    dir: outputs/bench/${now:%Y-%m-%d_%H-%M-%S}
