# Phase 2: free base, both hands in one environment; policies (weights, std, optimiser state) start
# from phase-1 checkpoints given by train.init_from=<phase-1 run dir>.
defaults:
  - /schema/curriculum@_here_
  - _self_

name: phase2
phases:
  - name: phase2
    fix_base: false
    shared_env: true
    init_from_previous: true
