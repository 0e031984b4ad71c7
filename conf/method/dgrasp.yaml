# D-Grasp-style baseline: no articulation features, trained directly with free objects.
# @package _global_ cannot be mixed into a group file, so the curriculum is set by the sweep
# (sweeps/baselines.yaml) or on the command line: method=dgrasp curriculum=none.
name: dgrasp
features:
  articulation: false
