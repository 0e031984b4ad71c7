# Grasp the object (one or two hands), lift it and carry it to a target 6-DoF pose (SPEC §1, §10).
# An episode is a grasp stage (the policy moves wrist and fingers) of grasp_steps, then motion
# synthesis until episode_length: the wrists are driven toward the target base pose with the
# synthesis gains (hand.synthesis_gains) while the policy keeps the fingers. Training, as in the
# paper, is the grasp stage only; the grasp protocol evaluates 300 + 300 steps.
defaults:
  - /schema/task/grasp@_here_
  - _self_

name: grasp
env_id: ArtiGrasp-Grasp-v1
hands: [right, left]
reference_kinds: [grasp]
episode_length: 300           # control steps (100 Hz): grasp_steps + synthesis steps
grasp_steps: 300
terminate_on_success: false  # gym.make's `terminated`: fail only (true: success too); training ignores success
reward_terms: [keypoint_position, pose_error, contact_fraction, contact_impulse, wrist_velocity,
               object_velocity, angle_error, base_displacement]
target_angle_range: [0.0, 0.0]  # keep the part closed
retarget_steps: null           # draw a new target every this many steps (null: one per episode; pinned targets stay)
target_base:                  # target base pose relative to the initial one (SPEC §10 grasp protocol)
  position_range: [[-0.15, 0.15], [-0.15, 0.15], [0.15, 0.45]]
  rotation_noise: 0.3
synthesis:                    # fraction of the remaining object-pose error per step: min(1, rate x k)
  schedule: profile            # profile: a minimum-jerk path of the base from where the stage found it to the
  duration: 1.5                #   target in `duration` s, wrists carried at their start offset (ours) |
                               # ramp: min(1, rate x k) of the remaining error per step (official), which
                               #   tosses the object out of the hand near the target (docs/differences.md)
  position_rate: 0.001         # ramp only
  rotation_rate: 0.0005
success:
  lift_height: 0.1            # m above its start (Suc.G); the protocol also asks it to hold to the end
init:
  pregrasp_offset: 0.10
  finger_scale: 0.3
  noise_xy: 0.02
  noise_z: 0.01
  noise_joint: 0.05
  inactive_offset: 0.30
