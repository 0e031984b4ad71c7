# GPU PhysX: thousands of sub-scenes in one process.
backend: physx_cuda
num_envs: 4096
device: cuda
solver_position_iterations: 20
