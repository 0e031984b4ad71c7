# @package _global_
# Table I / II row "D-Grasp": the same policy without articulation features, trained directly in
# the phase-2 setting (free base, both hands in one env); conf/method/dgrasp.yaml.
defaults:
  - override /method: dgrasp
  - override /curriculum: none
