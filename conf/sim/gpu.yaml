# GPU PhysX: thousands of sub-scenes in one process.
defaults:
  - /schema/sim@_here_
  - _self_

backend: physx_cuda
num_envs: 4096
device: cuda
compile: false   # unmeasured on a GPU (no run yet): sim.compile=true to try it
# Measured on the CPU backend only (docs/results.md#physics-settings): the GPU keeps these.
solver_position_iterations: 20
substeps: 4
