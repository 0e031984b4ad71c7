# PD+IK baseline (paper Table I): no learned policy. Every action is zero and the PD targets are the
# reference pose itself (residual_base=reference): fingers and wrist rotation at the reference,
# wrist translation = the reference wrist attached to the moving part (the IK wrist for
# articulation). Evaluate without a checkpoint: python -m src.evaluate method=pd_ik
defaults:
  - /schema/method@_here_
  - _self_

name: pd_ik
residual_base: reference     # overrides hand.residual_base when the env is built for evaluation
wrist_angle_lead: 0.1        # IK wrist: on the part turned this far (rad per step) toward ω̄
