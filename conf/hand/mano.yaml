# The MANO hand, built from the user's own MANO_*.pkl: python -m src.prepare mano.root=<dir>
# (src/assets/mano_hand.py). Same joints, names, order, frames and limits as the open hand.
# Gains, action scales and residual settings: those of the open hand (HandConfig in src/config/schema.py).
defaults:
  - /schema/hand@_here_
  - _self_

name: mano
urdf: ${oc.env:ARTIGRASP_DATA,${oc.env:HOME}/.artigrasp}/mano/mano_{side}.urdf
geometry: ${oc.env:ARTIGRASP_DATA,${oc.env:HOME}/.artigrasp}/mano/mano_{side}.geometry.json  # its size is MANO's mean shape: hand_length is unused
