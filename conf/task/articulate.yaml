# Open the articulated part to a target angle without moving the base (SPEC §1, §8).
# Its options and their defaults: ArticulateTask in src/config/schema.py (docs/reference/configuration.md).
defaults:
  - /schema/task/articulate@_here_
  - _self_
