# No curriculum: the phase-2 setting (free base, both hands together) from scratch.
name: none
phases:
  - name: phase2
    fix_base: false
    shared_env: true
    init_from_previous: false
