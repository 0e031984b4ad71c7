# GPU PhysX: thousands of sub-scenes in one process.
defaults:
  - /schema/sim@_here_
  - _self_

backend: physx_cuda
num_envs: 4096
device: cuda
solver_position_iterations: 20
# torch.compile the per-step math (state, features, rewards) into one fused kernel instead of
# hundreds of tiny ops. The first env build compiles it (20-30 s on 2 cores; cached on disk by
# torch inductor); on CPU it needs a C++ compiler. Same results (tests/test_step_math.py).
compile: false
