# The embedded default: one procedural object per ARCTIC category (assets/objects/procedural).
defaults:
  - /schema/objects@_here_
  - _self_

source: procedural
names: [box, espressomachine, ketchup, laptop, microwave, mixer, notebook, waffleiron]
reference_dir: null          # null: assets/references/procedural (<dir>/{train,test}/<object>.json)
reference_split: train       # train | test
friction: 1.0
