# @package _global_
# The full method.
ablation_name: none
