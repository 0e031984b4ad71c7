# CPU PhysX: ManiSkill allows one env per env object on CPU.
defaults:
  - /schema/sim@_here_
  - _self_

backend: physx_cpu
# num_envs > 1: that many worker processes (one single-env HandObjectEnv each, worker i seeded
# seed + i and given objects.names[i], [i + K], ... round-robin), stepped as one batched env
# (src.envs.parallel). Each worker wants a core of its own: more workers than cores only adds
# process switching. 1 keeps the env in the training process.
num_envs: 1
start_method: forkserver     # forkserver | spawn (never fork: SAPIEN state must not be inherited)
device: cpu                  # where the learners run
solver_position_iterations: 20
# torch.compile the per-step math (state, features, rewards) into one fused kernel instead of
# hundreds of tiny ops. The first env build compiles it (20-30 s on 2 cores; cached on disk by
# torch inductor); on CPU it needs a C++ compiler. Same results (tests/test_step_math.py).
compile: false
