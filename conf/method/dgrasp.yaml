# D-Grasp-style baseline (paper Table I): the same policy without articulation features, trained
# directly with free objects. The articulation wrist target is the reference wrist on the rotating
# part (as for every method here, SPEC §6). @package _global_ cannot be mixed into a group file, so
# the curriculum is set on the command line: method=dgrasp curriculum=none.
defaults:
  - /schema/method@_here_
  - _self_

name: dgrasp
features:
  articulation: false        # no I_art in the observation
wrist_angle_lead: 0.1        # articulation wrist by IK on the rotating part (rad per step toward ω̄)
