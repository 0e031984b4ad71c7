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
task:
  hands: [right, left]
generate:
  objects: [box, laptop]     # chained one after another (paper Fig. 8)
  grasp_reference: 0         # which of each object's grasp references (index, wraps around)
  articulation_reference: 0  # which of its articulation references
  seed: 0                    # seeds object i's reset (seed + i): the dynamic task draws its target pose and angle
  keyframes: 4               # frames side by side in <stem>_keyframes.png (matplotlib; 0: none)
  video: auto                # <stem>.mp4 via SAPIEN's renderer: auto (where Vulkan exists) | true | false
  fps: 25                    # video frames per second of motion time

hydra:
  run:
    dir: outputs/generate/${now:%Y-%m-%d_%H-%M-%S}
