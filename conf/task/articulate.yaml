# Open the articulated part to a target angle without moving the base (SPEC §1, §8).
defaults:
  - /schema/task/articulate@_here_
  - _self_

name: articulate
env_id: ArtiGrasp-Articulate-v1
hands: [right, left]          # phase 1 trains each in its own env; phase 2 both in one
reference_kinds: [articulate] # which references of objects.reference_dir the episodes draw
episode_length: 300           # control steps (100 Hz)
# Reward terms of this task (src/mdp/rewards.py), weighted by reward.weights; base_displacement
# only counts while the base is free.
terminate_on_success: false  # gym.make's `terminated`: fail only (true: success too); training ignores success
reward_terms: [keypoint_position, pose_error, contact_fraction, contact_impulse, wrist_velocity,
               object_velocity, angle_error, base_displacement]
target_angle_range: [0.5, 1.5]  # rad, ω̄ ~ U(lo, hi) per episode
retarget_steps: null           # draw a new target every this many steps (null: one per episode; pinned targets stay)
target_base:                  # target 6-DoF base pose, relative to its initial pose: stay put
  position_range: [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]  # m, x, y, z offsets ~ U(lo, hi)
  rotation_noise: 0.0         # rad per axis ~ U(-r, r)
synthesis:                    # motion synthesis (unused here; see task/grasp.yaml)
  schedule: profile            # profile: a minimum-jerk path of the base from where the stage found it to the
  duration: 1.5                #   target in `duration` s, wrists carried at their start offset (ours) |
                               # ramp: min(1, rate x k) of the remaining error per step (official), which
                               #   tosses the object out of the hand near the target (docs/differences.md)
  position_rate: 0.001         # ramp only
  rotation_rate: 0.0005
success:
  open_threshold: 0.3         # rad opened (Suc.A, SPEC §10) ...
  slip_distance: 0.4          # ... while the base moved less than this (m): the official "no slip" check
init:
  pregrasp_offset: 0.10       # m, along object centre -> wrist (z halved)
  finger_scale: 0.3           # initial fingers = 0.3 x reference
  noise_xy: 0.02              # phase-1 noise (m)
  noise_z: 0.01               # a fixed +1 cm, as in the official code
  noise_joint: 0.05           # rad, wrist rotation + fingers
  inactive_offset: 0.30       # m: where hands a reference does not use are parked
