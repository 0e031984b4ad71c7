# Dynamic object grasping and articulation (SPEC §1): grasp -> relocate -> release -> move to the
# articulation pre-grasp -> articulate. Training (sequence.compose: false) trains the paper's unified
# policy per hand on a mix of grasp and articulation references, one reference per episode;
# evaluation and generation (sequence.compose: true) run the composed sequence, whose stage lengths
# are below.
# Its options and their defaults: DynamicTask in src/config/schema.py (docs/reference/configuration.md).
defaults:
  - /schema/task/dynamic@_here_
  - _self_
