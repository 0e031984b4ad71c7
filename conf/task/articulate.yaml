# Open the articulated part to a target angle without moving the base (SPEC §1, §8).
name: articulate
env_id: ArtiGrasp-Articulate-v1
hands: [right, left]          # phase 1 trains each in its own env; phase 2 both in one
episode_length: 300           # control steps (100 Hz)
target_angle_range: [0.5, 1.5]
init:
  pregrasp_offset: 0.10       # m, along object centre -> wrist (z halved)
  finger_scale: 0.3           # initial fingers = 0.3 x reference
  noise_xy: 0.02              # phase-1 noise (m)
  noise_z: 0.01
  noise_joint: 0.05           # rad, wrist rotation + fingers
