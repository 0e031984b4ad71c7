# The shipped open hand: MANO topology, published anthropometry (src/assets/hand.py).
defaults:
  - /schema/hand@_here_
  - _self_

name: open
hand_length: 0.19            # m, wrist to middle fingertip; URDFs are regenerated if it differs
urdf: null                   # null: assets/hands/open_<side>.urdf
gains:                       # PD gains (SAPIEN drives; ManiSkill turns off gravity on hand links)
  wrist_translation_p: 400.0
  wrist_translation_d: 20.0
  wrist_rotation_p: 50.0
  wrist_rotation_d: 0.5
  finger_p: 50.0
  finger_d: 0.2
  force_limit: 1000.0
synthesis_gains:             # wrist stiffness while motion synthesis carries the object (SPEC §2: P 1000);
  wrist_translation_p: 1000.0  # applied through the drives above by scaling the target error, so
  # the switch is per env at run time on both backends; damping stays. The scaling is a feedback at
  # the 100 Hz control rate: the rotation drives (P 50, D 0.5) settle within one control step, so
  # scaling their error by 1000/50 = 20 diverges (the wrist spins, the object is dropped). They keep
  # their own stiffness: ratio 1. The translation drives (time constant ~5 steps) take 2.5x stably.
  wrist_rotation_p: 50.0
wrist_action_frame: root     # wrist-translation residual: root (paper: the hand's root frame) | opening (the
                             # part's opening frame at the reference wrist: +x opens the part; CPU presets)
residual_base: current       # fingers/wrist rotation: residual on the current joints (paper) | reference
action_scales:               # residual action scales (SPEC §6)
  wrist_translation: 0.001
  wrist_rotation: 0.01
  fingers: 0.015
