# r = r_im + r_task (paper eq. 2-8, Table III). Signed terms x positive weights; each logged.
defaults:
  - /schema/reward@_here_
  - _self_

weights:
  keypoint_position: 3.0     # x tip_ratio on fingertips -> 12.0
  pose_error: 0.2
  contact_fraction: 1.5
  contact_impulse: 1.5
  wrist_velocity: 0.5
  object_velocity: 0.2
  angle_error: 1.5
  angle_progress: 0.0        # tanh((ω̄ − ω) / 0.1) · ω̇: not in the paper
  angle_precision: 0.0       # exp(−(ω̄ − ω)² / 0.1²): not in the paper; experiment=learn_track turns it on
  base_displacement: 0.2     # only while the base is free
tip_ratio: 4.0
impulse_cap_per_kg: 5.0      # lambda: impulse cap = lambda x m_o (N s per substep)
clip: 10.0                   # each weighted term clipped to [-clip, clip]
