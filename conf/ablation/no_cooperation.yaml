# @package _global_
# Paper Table V "w/o cooperation": the phase-1 setting throughout (separate envs, fixed base).
defaults:
  - override /curriculum: phase1
ablation_name: no_cooperation
