# ArtiGrasp: articulation features on, curriculum as configured.
# The method schema's defaults are this method (MethodConfig in src/config/schema.py).
defaults:
  - /schema/method@_here_
  - _self_
