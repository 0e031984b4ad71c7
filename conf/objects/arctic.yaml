# ARCTIC objects imported from the user's download: python -m src.prepare arctic.root=<dir> mano.root=<dir>
# (src/assets/arctic.py). The registry finds them in $ARTIGRASP_DATA/arctic/objects (default ~/.artigrasp).
source: arctic
names: [box, espressomachine, ketchup, laptop, microwave, mixer, notebook, waffleiron]
reference_dir: ${oc.env:ARTIGRASP_DATA,${oc.env:HOME}/.artigrasp}/arctic/references/train
friction: 1.0
