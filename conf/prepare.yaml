# Data preparation: python -m src.prepare [key=value ...]   (docs/arctic_mano.md)
#   no arguments             rebuild the shipped defaults: open hands, procedural objects, their references
#   arctic.root=<data dir>   import ARCTIC objects from <dir>/meta/object_vtemplates (+ references, with mano.root)
#   mano.root=<models dir>   build the MANO hands from <dir>/MANO_RIGHT.pkl and MANO_LEFT.pkl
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

hydra:
  output_subdir: null
  run:
    dir: .
