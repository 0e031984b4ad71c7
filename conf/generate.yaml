# Generation entry point: python -m src.generate [checkpoint=<run dir>] generate.objects=[box,laptop]
#                         python -m src.generate motion=<motion file>     # pictures of a saved motion
# Runs the dynamic task's composed sequence once per object, one after another, and writes motion
# files (src/eval/motion.py) and sequence.json into the run dir. Without a checkpoint the hands
# follow their references with zero residuals (PD+IK); with one, hands, method and agent come from
# the training run's config.
defaults:
  - config
  - /schema/generate@generate
  - override task: dynamic
  - _self_

checkpoint: null             # a training run dir: its policies (null: zero residuals, PD+IK)
motion: null                 # a motion file (.npz): draw its pictures only, nothing simulated
# generate: GenerateSettings in src/config/schema.py (generate.objects, generate.video, ...)

hydra:
  run:
    dir: outputs/generate/${now:%Y-%m-%d_%H-%M-%S}
