# @package _global_
# Paper Table V "w/o curriculum": train the phase-2 setting from scratch.
defaults:
  - override /curriculum: none
ablation_name: no_curriculum
