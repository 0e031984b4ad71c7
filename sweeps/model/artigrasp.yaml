# @package _global_
# Table I / II row "ArtiGrasp": articulation features on, phase 1 (fixed base, one env per hand)
# then phase 2 (free base, both hands in one env) in one run.
defaults:
  - override /method: artigrasp
  - override /curriculum: full
