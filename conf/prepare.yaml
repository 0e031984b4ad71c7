# Data preparation: python -m src.prepare [key=value ...]   (docs/arctic_mano.md)
#   no arguments             rebuild the shipped defaults: open hands, procedural objects, their references
#   arctic.root=<data dir>   import ARCTIC objects from <dir>/meta/object_vtemplates (+ references, with mano.root)
#   mano.root=<models dir>   build the MANO hands from <dir>/MANO_RIGHT.pkl and MANO_LEFT.pkl
#   physx_gpu=true           download SAPIEN's PhysX GPU library (sim=gpu needs it) into ~/.sapien/physx/<version>/
#   physx_gpu_lib=<file>     install it from a libPhysXGpu_64.so or linux-so.zip you brought (no network needed)
# ARCTIC and MANO outputs are licence-restricted: they go to `out`, which must lie outside the repository.
defaults:
  - /schema/shipped@shipped
  - /schema/arctic@arctic
  - /schema/mano@mano
  - objects: arctic          # objects.names: which objects to build (the training configs' key, too)
  - hand: open               # accepted so `hand=mano mano.root=<dir>` reads like the training command
  - _self_
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

out: ${oc.env:ARTIGRASP_DATA,${oc.env:HOME}/.artigrasp}
# objects.names defaults to the paper's eight objects (SPEC §3); capsulemachine, phone and scissors
# import on request (objects.names=[phone]), with a warning.

# shipped, arctic and mano: ShippedAssets, ArcticImport and ManoImport in src/config/schema.py

# SAPIEN's PhysX GPU library (docs/gpu.md): no wheel holds it, and SAPIEN downloads it when the
# first GPU env is made, which fails on a node without network. Get it ahead, where a network exists.
physx_gpu: false             # true: download it into ~/.sapien/physx/<PhysX version>/ (where SAPIEN loads it)
physx_gpu_lib: null          # a libPhysXGpu_64.so or SAPIEN's release linux-so.zip: installed there

hydra:
  output_subdir: null
  run:
    dir: .
