# @package _global_
# Paper Table V "w/o art. features": the full method (phase 1 -> phase 2) with I_art removed from
# the observation.
defaults:
  - override /curriculum: full
ablation_name: no_art_features
method:
  features:
    articulation: false
