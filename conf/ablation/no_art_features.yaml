# @package _global_
# Paper Table V "w/o art. features": I_art removed from the observation.
ablation_name: no_art_features
method:
  features:
    articulation: false
