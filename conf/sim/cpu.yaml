# CPU PhysX: ManiSkill allows one env per env object on CPU.
backend: physx_cpu
num_envs: 1
device: cpu                  # where the learners run
solver_position_iterations: 20
