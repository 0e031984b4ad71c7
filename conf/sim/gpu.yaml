# GPU PhysX: thousands of sub-scenes in one process.
backend: physx_cuda
num_envs: 4096
device: cuda
solver_position_iterations: 20
# torch.compile the per-step math (state, features, rewards) into a few fused kernels: far fewer
# tiny-op dispatches per step; the first step compiles (about a minute on 2 cores, cached on disk).
compile: false
