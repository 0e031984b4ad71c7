# ArtiGrasp: articulation features on, curriculum as configured.
defaults:
  - /schema/method@_here_
  - _self_

name: artigrasp
features:
  articulation: true
wrist_angle_lead: 0.0        # wrist guidance on the part as it is (SPEC §6)
