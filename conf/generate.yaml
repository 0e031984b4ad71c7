# Generation entry point: python -m src.generate [checkpoint=<run dir>] generate.objects=[box,laptop]
# Runs the dynamic task's composed sequence once per object, one after another, and writes motion
# files (src/eval/motion.py) and sequence.json into the run dir. Without a checkpoint the hands
# follow their references with zero residuals (PD+IK); with one, hands, method and agent come from
# the training run's config.
defaults:
  - config
  - override task: dynamic
  - _self_

checkpoint: null
task:
  hands: [right, left]
generate:
  objects: [box, laptop]     # chained one after another (paper Fig. 8)
  grasp_reference: 0         # which of each object's grasp references (index, wraps around)
  articulation_reference: 0  # which of its articulation references
  seed: 0                    # target poses and angles are drawn as in the dynamic protocol

hydra:
  run:
    dir: outputs/generate/${now:%Y-%m-%d_%H-%M-%S}
