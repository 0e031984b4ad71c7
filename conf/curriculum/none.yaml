# No curriculum: the phase-2 setting (free base, both hands together) from scratch.
defaults:
  - /schema/curriculum@_here_
  - _self_

name: none
phases:
  - name: phase2
    fix_base: false
    shared_env: true
