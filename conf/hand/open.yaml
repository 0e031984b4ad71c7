# The shipped open hand: MANO topology, published anthropometry (src/assets/hand.py).
# The hand schema's defaults are this hand (HandConfig in src/config/schema.py).
defaults:
  - /schema/hand@_here_
  - _self_
