# CPU PhysX: ManiSkill allows one env per env object on CPU.
# The sim schema's defaults are this backend (SimConfig in src/config/schema.py).
defaults:
  - /schema/sim@_here_
  - _self_
