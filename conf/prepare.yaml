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

shipped:
  enabled: null              # null: only when neither arctic.root nor mano.root is given
  root: null                 # null: the repository's assets/ (hands/, objects/procedural/, references/procedural/)

arctic:
  root: null                 # ARCTIC's data folder, the one holding meta/ and raw_seqs/
  seqs_dir: null             # null: <root>/raw_seqs (references and rest poses); or image-based estimates in the same layout
  image_based: false         # marks the references as image-based (provenance) and writes them apart
  references: true           # extract references (needs mano.root too)
  masses: {}                 # per-object overrides, e.g. {box: {top: 0.13, bottom: 1.0}}; default: ArtiGrasp's table
  limits: {}                 # per-object [lower, upper] rad; default [0, pi], espresso 1.5, ketchup 2.5
  rest_quats: {}             # per-object rest orientation (w, x, y, z), canonical -> world; default: as the
                             # object stands in the sequences' first frames, else on its largest flat face
  coacd: {threshold: 0.05, max_hulls: 16, seed: 0}
  cache_dir: null            # CoACD hull cache; null: <out>/cache/coacd
  extraction:
    fps: 30.0
    contact_threshold: 0.005     # m, vertex to part surface
    speed_threshold: 0.05        # m/s, base speed of a grasp
    angle_speed_threshold: 0.1   # rad/s, opening speed of an articulation
    smooth_frames: 5
    min_frames: 5
    max_gap: 2
    surface_spacing: 0.002       # m, surface sampling of the parts
  split:
    train_fraction: 0.65
    seed: 0

mano:
  root: null                 # the folder with MANO_RIGHT.pkl / MANO_LEFT.pkl (mano_v1_2/models)
  total_mass: 0.35           # kg per hand, shared by the links by hull volume

hydra:
  output_subdir: null
  run:
    dir: .
