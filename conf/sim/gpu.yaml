# GPU PhysX: thousands of sub-scenes in one process.
backend: physx_cuda
num_envs: 4096
device: cuda
solver_position_iterations: 20
# torch.compile the per-step math (state, features, rewards) into one fused kernel instead of
# hundreds of tiny ops. The first env build compiles it (20-30 s on 2 cores; cached on disk by
# torch inductor); on CPU it needs a C++ compiler. Same results (tests/test_step_math.py).
compile: false
# PhysX's GPU buffers, sized once for all sub-scenes together (ManiSkill's GPUMemoryConfig, passed
# as the env's sim config). PhysX only warns when one is too small ("Contact buffer overflow
# detected", "Patch buffer overflow detected", "... foundLostPairsCapacity ...", "Collision stack
# overflow detected") and then drops contacts or pairs: raise the one it names, e.g.
# sim.gpu_memory.max_rigid_contact_count=8388608. The first three are raised from ManiSkill's
# defaults as a start, not yet measured at 4096 envs; the rest are ManiSkill's.
gpu_memory:
  max_rigid_contact_count: 4194304              # 2^22 (ManiSkill: 2^19)
  max_rigid_patch_count: 1048576                # 2^20 (ManiSkill: 2^18)
  found_lost_pairs_capacity: 67108864           # 2^26 (ManiSkill: 2^25)
  temp_buffer_capacity: 16777216                # 2^24, "PxgPinnedHostLinearMemoryAllocator: overflowing initial allocation size"
  heap_capacity: 67108864                       # 2^26
  found_lost_aggregate_pairs_capacity: 1024     # 2^10
  total_aggregate_pairs_capacity: 1024          # 2^10
  collision_stack_size: 4194304                 # 64*64*1024
