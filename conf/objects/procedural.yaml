# The embedded default: one procedural object per ARCTIC category (assets/objects/procedural).
defaults:
  - /schema/objects@_here_
  - _self_

names: [box, espressomachine, ketchup, laptop, microwave, mixer, notebook, waffleiron]
