# Dynamic object grasping and articulation (SPEC §1): grasp -> relocate -> release -> move to the
# articulation pre-grasp -> articulate. Training (sequence.compose: false) trains the paper's unified
# policy per hand on a mix of grasp and articulation references, one reference per episode;
# evaluation and generation (sequence.compose: true) run the composed sequence, whose stage lengths
# are below.
defaults:
  - /schema/task/dynamic@_here_
  - _self_

name: dynamic
env_id: ArtiGrasp-Dynamic-v1
hands: [right, left]
reference_kinds: [grasp, articulate]
episode_length: 300           # training episodes; the composed sequence lasts sum(sequence.*_steps)
terminate_on_success: false  # gym.make's `terminated`: fail only (true: success too); training ignores success
reward_terms: [keypoint_position, pose_error, contact_fraction, contact_impulse, wrist_velocity,
               object_velocity, angle_error, base_displacement]
target_angle_range: [0.5, 1.5]  # articulation references in training; grasp references keep 0
retarget_steps: null           # draw a new target every this many steps (null: one per episode; pinned targets stay)
target_base:                  # training: the base's goal is where it starts
  position_range: [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
  rotation_noise: 0.0
synthesis:
  schedule: profile            # profile: a minimum-jerk path of the base from where the stage found it to the
  duration: 1.5                #   target in `duration` s, wrists carried at their start offset (ours) |
                               # ramp: min(1, rate x k) of the remaining error per step (official), which
                               #   tosses the object out of the hand near the target (docs/differences.md)
  position_rate: 0.001         # ramp only
  rotation_rate: 0.0005
success:
  open_threshold: 0.3         # articulation references in training (as task/articulate.yaml)
  slip_distance: 0.4
  lift_height: 0.1            # grasp references in training (as task/grasp.yaml)
  position_error: 0.05        # composed sequence (Suc.T): final PE < 0.05 m,
  orientation_error: 0.2      # AE < 0.2 rad,
  angle_error: 0.5            # AAE < 0.5 rad
sequence:
  compose: false
  grasp_steps: 260            # the official compose_eval's lengths (reference/artigrasp_dgrasp.md §9)
  lift_steps: 150             # synthesis toward the initial pose raised by lift_height
  lift_height: 0.15
  relocate_steps: 300         # synthesis toward the target base pose (back on the table)
  release_steps: 60           # fingers open, wrist retreats release_distance along object centre -> wrist
  release_distance: 0.10
  transit_steps: 100          # scripted wrist path to the articulation pre-grasp, arcing transit_lift up
  transit_lift: 0.15
  articulate_steps: 400
  target_base:                # SPEC §10 dynamic protocol: x, y in [-0.1, -0.05] m, z 0, yaw ±0.4 rad
    position_range: [[-0.1, -0.05], [-0.1, -0.05], [0.0, 0.0]]
    yaw_range: 0.4
  target_angle_range: [0.5, 0.6]
init:
  pregrasp_offset: 0.10
  finger_scale: 0.3
  noise_xy: 0.02
  noise_z: 0.01
  noise_joint: 0.05
  inactive_offset: 0.30
