# Grasp the object (one or two hands), lift it and carry it to a target 6-DoF pose (SPEC §1, §10).
# An episode is a grasp stage (the policy moves wrist and fingers) of grasp_steps, then motion
# synthesis until episode_length: the wrists are driven toward the target base pose with the
# synthesis gains (hand.synthesis_gains) while the policy keeps the fingers. Training, as in the
# paper, is the grasp stage only; the grasp protocol evaluates 300 + 300 steps.
# Its options and their defaults: GraspTask in src/config/schema.py (docs/reference/configuration.md).
defaults:
  - /schema/task/grasp@_here_
  - _self_
