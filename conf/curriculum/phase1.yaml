# Phase 1: base fixed to the table, each hand in its own environment, one policy per hand.
defaults:
  - /schema/curriculum@_here_
  - _self_

name: phase1
phases:
  - name: phase1             # fixed base, one env per hand, fresh policies (a Phase's defaults)
