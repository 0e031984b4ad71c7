# Scripted controller (issue: is each reference solvable?): no learned policy. It reads only the
# policy's observation Φ and writes the policy's residual action on the reference pose
# (src/eval/scripted.py): a wrist push along the part's opening direction with a feed-forward
# against gravity, or the reference grasp with a squeeze; motion synthesis carries grasps.
# Evaluate without a checkpoint: python -m src.evaluate method=scripted protocol=articulate
defaults:
  - /schema/method@_here_
  - _self_

name: scripted
residual_base: reference     # overrides hand.residual_base when the env is built for evaluation
scripted:                    # (the controller reads I_art: method.features.articulation stays true)
  feed_forward: 0.0025       # m: holds a lid against gravity (without it the box lid stops short)
  angle_gain: 0.3            # m per rad of target-angle error (steady error ~0.03 rad on the espresso machine)
  velocity_gain: 0.03        # m per rad/s of opening speed (damps the stiffer law)
  max_push: 0.015            # m: a 3 cm push on the closed box lid slides the fingertips past its edge
  squeeze: 0.0               # grasps: extra finger flexion, fraction of the reference angles
