# The MANO hand, built from the user's own MANO_*.pkl: python -m src.prepare mano.root=<dir>
# (src/assets/mano_hand.py). Same joints, names, order, frames and limits as the open hand.
defaults:
  - /schema/hand@_here_
  - _self_

name: mano
hand_length: 0.19            # unused by the MANO hand (its size is MANO's mean shape)
urdf: ${oc.env:ARTIGRASP_DATA,${oc.env:HOME}/.artigrasp}/mano/mano_{side}.urdf
geometry: ${oc.env:ARTIGRASP_DATA,${oc.env:HOME}/.artigrasp}/mano/mano_{side}.geometry.json
gains:                       # PD gains (SAPIEN drives; ManiSkill turns off gravity on hand links)
  wrist_translation_p: 400.0
  wrist_translation_d: 20.0
  wrist_rotation_p: 50.0
  wrist_rotation_d: 0.5
  finger_p: 50.0
  finger_d: 0.2
  force_limit: 1000.0
synthesis_gains:             # wrist stiffness during motion synthesis (see hand/open.yaml)
  wrist_translation_p: 1000.0
  wrist_rotation_p: 50.0     # = gains.wrist_rotation_p: a scaled rotation error diverges (hand/open.yaml)
wrist_action_frame: root     # wrist-translation residual: root (paper: the hand's root frame) | opening (the
                             # part's opening frame at the reference wrist: +x opens the part; CPU presets)
residual_base: current       # fingers/wrist rotation: residual on the current joints (paper) | reference
action_scales:               # residual action scales (SPEC §6)
  wrist_translation: 0.001
  wrist_rotation: 0.01
  fingers: 0.015
