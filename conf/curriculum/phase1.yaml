# Phase 1: base fixed to the table, each hand in its own environment, one policy per hand.
defaults:
  - /schema/curriculum@_here_
  - _self_

name: phase1
phases:
  - name: phase1
    fix_base: true
    shared_env: false
    init_from_previous: false
