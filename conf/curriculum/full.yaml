# Phase 1 then phase 2 in one run; phase 2 starts from this run's phase-1 checkpoint.
defaults:
  - /schema/curriculum@_here_
  - _self_

name: full
phases:
  - name: phase1             # fixed base, one env per hand (a Phase's defaults)
  - name: phase2
    fix_base: false
    shared_env: true
    init_from_previous: true
