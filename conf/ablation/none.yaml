# @package _global_
# Paper Table V "full method": phase 1 (fixed base, one env per hand) then phase 2 (free base, both
# hands together, policies initialised from phase 1).
defaults:
  - override /curriculum: full
ablation_name: none
