# ARCTIC objects imported from the user's download: python -m src.prepare arctic.root=<dir> mano.root=<dir>
# (src/assets/arctic.py). The registry finds them in $ARTIGRASP_DATA/arctic/objects (default ~/.artigrasp).
defaults:
  - /schema/objects@_here_
  - _self_

source: arctic
names: [box, espressomachine, ketchup, laptop, microwave, mixer, notebook, waffleiron]
# References: <reference_dir>/<reference_split>/<object>.json, as prepare writes them
# ($ARTIGRASP_DATA/arctic/references/{train,test}/). A run's saved config keeps the resolved path.
reference_dir: ${oc.env:ARTIGRASP_DATA,${oc.env:HOME}/.artigrasp}/arctic/references
