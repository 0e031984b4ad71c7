"""Build data: the shipped defaults, or ARCTIC objects and references and the MANO hand; and get
SAPIEN's PhysX GPU library for sim=gpu.

``python -m src.prepare`` (Hydra app, ``conf/prepare.yaml``; see docs/arctic_mano.md). Every step
writes into a staging folder first and moves its results into place only when all steps have
succeeded, so a failure leaves the output as it was (the content-addressed CoACD cache is the one
thing written along the way). ``physx_gpu=true`` downloads the PhysX GPU library into SAPIEN's folder
(where a network exists, e.g. a cluster's login node), ``physx_gpu_lib=<.so or .zip>`` installs a
copy brought along (docs/gpu.md; ``src.envs.physx_gpu``).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from src.assets.registry import ARCTIC_OBJECTS, PROCEDURAL_OBJECTS, REPO_ROOT
from src.cli import hydra_app
from src.progress import Progress

PAPER_OBJECTS = PROCEDURAL_OBJECTS


def _log(msg: str) -> None:
    print(msg, flush=True)


class _Staging:
    """A temp folder inside ``root``; ``commit`` moves (relative path) units into ``root``."""

    def __init__(self, root: Path):
        self.root = root
        self._created = not root.exists()
        root.mkdir(parents=True, exist_ok=True)
        self.dir = Path(tempfile.mkdtemp(dir=root, prefix=".prepare-staging-"))
        self.units: list[str] = []
        self.removals: list[str] = []

    def path(self, rel: str, unit: bool = True) -> Path:
        if unit:
            self.units.append(rel)
        return self.dir / rel

    def commit(self) -> None:
        old = self.dir / ".replaced"
        for k, rel in enumerate(self.units + self.removals):
            dst = self.root / rel
            if dst.exists():
                old.mkdir(exist_ok=True)
                os.replace(dst, old / str(k))
            if rel in self.units:
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(self.dir / rel, dst)
        self.discard(keep_root=True)

    def discard(self, keep_root: bool = False) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)
        if self._created and not keep_root and self.root.is_dir() and not any(self.root.iterdir()):
            self.root.rmdir()


def _staged(root: Path, build: Callable[[_Staging], None]) -> None:
    stage = _Staging(root)
    try:
        build(stage)
    except BaseException:
        stage.discard()
        raise
    stage.commit()


# --- shipped defaults -------------------------------------------------------------------------
def build_shipped(root: Path, objects: list[str]) -> None:
    from src.assets.hand import write_open_hands
    from src.assets.objects import DEFAULT_CACHE, build_all
    from src.assets.registry import object_asset
    from src.references.synthesize import synthesize_object, write_splits

    names = [n for n in objects if n in PROCEDURAL_OBJECTS]
    skipped = [n for n in objects if n not in PROCEDURAL_OBJECTS]
    if skipped:
        _log(f"[shipped] no procedural stand-in for {skipped}; skipped")

    def build(stage: _Staging) -> None:
        _log("[shipped] open hands")
        for p in write_open_hands(stage.path("hands", unit=False)):
            stage.units.append(f"hands/{p.name}")
        _log(f"[shipped] procedural objects: {', '.join(names)}")
        build_all(stage.path("objects/procedural", unit=False), names, cache_dir=DEFAULT_CACHE)
        for n in names:
            stage.units.append(f"objects/procedural/{n}")
            # Made and checked by the simulator, as `python -m src.references.synthesize` does.
            refs, _ = synthesize_object(object_asset(n, "procedural", root=stage.dir / "objects/procedural"))
            stage.path("references/procedural", unit=False)
            for path in write_splits(stage.dir / "references/procedural", n, refs):
                stage.units.append(str(path.relative_to(stage.dir)))
            _log(f"[shipped] references {n}: {len(refs)}")

    _staged(root, build)


# --- ARCTIC and MANO ----------------------------------------------------------------------------
def _check_out(out: Path) -> Path:
    out = out.expanduser().resolve()
    if out == REPO_ROOT or REPO_ROOT in out.parents:
        raise ValueError(
            f"out={out} is inside the repository; ARCTIC/MANO-derived files must not be committed. "
            "Use the default ($ARTIGRASP_DATA or ~/.artigrasp) or another folder outside it"
        )
    return out


def _check_objects(objects: list[str]) -> list[str]:
    unknown = [n for n in objects if n not in ARCTIC_OBJECTS]
    if unknown:
        raise ValueError(f"objects has unknown names {unknown}; ARCTIC objects: {list(ARCTIC_OBJECTS)}")
    extra = [n for n in objects if n not in PAPER_OBJECTS]
    if extra:
        warnings.warn(
            f"importing {extra}, which the paper excludes (SPEC §3); their parts may be too thin or have no clear base",
            stacklevel=2,
        )
    return list(dict.fromkeys(objects))


def prepare_data(cfg: DictConfig) -> None:
    from src.assets.arctic import check_template, import_object, resolve_root
    from src.assets.mano_hand import load_mano, mano_paths, write_mano_hands
    from src.references.arctic import ExtractionSettings, find_sequences, load_sequence

    arctic_root, mano_root = cfg.arctic.root, cfg.mano.root
    out = _check_out(Path(str(cfg.out)))
    objects = _check_objects(list(cfg.objects.names)) if arctic_root is not None else []
    want_refs = arctic_root is not None and bool(cfg.arctic.references)
    predictions_dir = cfg.arctic.get("predictions")
    ref_set = "references_image_based" if cfg.arctic.image_based else "references"
    # Everything that can be checked cheaply is checked before anything is built.
    models, sequences, seqs_dir = {}, [], None
    if mano_root is not None:
        models = {side: load_mano(p, side) for side, p in mano_paths(mano_root).items()}
    if arctic_root is not None:
        arctic_root = resolve_root(arctic_root)
        for n in objects:
            check_template(arctic_root, n)
        if want_refs and not models:
            _log(
                "[references] skipped: extraction needs the MANO model (hands_mean, joints, skinning); "
                "pass mano.root=<dir with MANO_*.pkl>"
            )
            want_refs = False
        seqs_dir = Path(cfg.arctic.seqs_dir or Path(arctic_root) / "raw_seqs").expanduser()
        if want_refs:
            sequences = [load_sequence(*f) for f in find_sequences(seqs_dir, objects)]
            _log(f"[references] {len(sequences)} sequences in {seqs_dir}")
    predictions = _load_predictions(predictions_dir, arctic_root, models, objects) if predictions_dir else []
    settings = ExtractionSettings(
        **OmegaConf.to_container(cfg.arctic.extraction), image_based=bool(cfg.arctic.image_based)
    )
    cache = Path(cfg.arctic.cache_dir).expanduser() if cfg.arctic.cache_dir else out / "cache" / "coacd"

    def build(stage: _Staging) -> None:
        if models:
            t = time.time()
            write_mano_hands(mano_root, stage.path("mano"), float(cfg.mano.total_mass), log=_log)
            _log(f"[mano] done in {time.time() - t:.1f} s -> {out / 'mano'}")
        progress = Progress(len(objects), label="[arctic]")
        for i, n in enumerate(objects, 1):
            t = time.time()
            urdf = import_object(
                n,
                arctic_root,
                stage.path("arctic/objects", unit=False),
                cache_dir=cache,
                masses=OmegaConf.to_container(cfg.arctic.masses),
                limits=OmegaConf.to_container(cfg.arctic.limits),
                coacd=OmegaConf.to_container(cfg.arctic.coacd),
                rest_quats=OmegaConf.to_container(cfg.arctic.rest_quats),
                seqs_dir=seqs_dir if seqs_dir is not None and seqs_dir.is_dir() else None,
            )
            stage.units.append(f"arctic/objects/{n}")
            rest = json.loads((urdf.parent / "meta.json").read_text())["rest_pose"]["method"]
            progress.update(i)
            progress.write(
                f"[arctic] ({i}/{len(objects)}) {n}: {time.time() - t:.1f} s -> "
                f"{out / 'arctic/objects' / n / urdf.name} (rest pose: {rest}) | {progress.summary()}"
            )
        progress.close()
        # The predictions' subjects are held out (the paper: its validation subject): none of their
        # frames trains a policy that is then scored on the image-based references or their twins.
        held_out = sorted({pred.subject for pred in predictions})
        if want_refs:
            _log_finger_clipping(sequences, models)
            refs = _extract(stage, objects, sequences, models, settings, arctic_root, cfg, ref_set, held_out)
            _log_reference_clipping(refs)
        if predictions:
            _extract_predictions(stage, predictions, models, settings, arctic_root, seqs_dir)

    _staged(out, build)
    _log(f"[prepare] wrote {out}")
    from src.assets.registry import arctic_root as default_arctic_root

    if default_arctic_root().parent.parent.resolve() != out:
        _log(
            f"[prepare] training looks in $ARTIGRASP_DATA (now {default_arctic_root().parent.parent}); "
            f"run it with ARTIGRASP_DATA={out}"
        )


def _extract(stage, objects, sequences, models, settings, arctic_root, cfg, ref_set, held_out=()) -> None:
    from src.assets.arctic import load_part_meshes
    from src.references.arctic import PartSurfaces, extract_sequence
    from src.references.schema import save_references
    from src.references.splits import split_references

    total = {"train": 0, "test": 0}
    progress = Progress(len(sequences), label="[references]")  # sequences of all objects
    written = []
    for n in objects:
        seqs = [s for s in sequences if s.object == n]
        if not seqs:
            _log(f"[references] {n}: no sequences; nothing written")
            continue
        surfaces = PartSurfaces(load_part_meshes(arctic_root, n), settings.surface_spacing)
        refs = []
        for k, seq in enumerate(seqs, 1):
            t = time.time()
            found = extract_sequence(seq, surfaces, models, settings)
            refs += found
            progress.update(progress.done + 1)
            progress.write(
                f"[references] {n} ({k}/{len(seqs)}) {seq.subject}/{seq.name}: {len(found)} "
                f"({time.time() - t:.1f} s) | {progress.summary()}"
            )
        kept = [r for r in refs if r.provenance["subject"] not in held_out]
        train, test = split_references(kept, float(cfg.arctic.split.train_fraction), int(cfg.arctic.split.seed))
        test += [r for r in refs if r.provenance["subject"] in held_out]
        for name, part in (("train", train), ("test", test)):
            rel = f"arctic/{ref_set}/{name}/{n}.json"
            if part:
                save_references(stage.path(rel), part)
            else:
                stage.removals.append(rel)  # a stale file from an earlier run would mislead
            total[name] += len(part)
        _log(f"[references] {n}: {len(train)} train / {len(test)} test")
        written += refs
    progress.close()
    _log(
        f"[references] total {total['train']} train / {total['test']} test"
        + (f" (subjects {list(held_out)} held out of train: they have image predictions)" if held_out else "")
    )
    return written


def _load_predictions(predictions_dir, arctic_root, models, objects) -> list:
    """ARCTIC's prediction folders of the requested objects, read and checked before anything is built."""
    from src.references.predictions import find_prediction_folders, load_predictions

    if arctic_root is None or not models:
        raise ValueError(
            "arctic.predictions needs arctic.root (the cameras in meta/misc.json, the object templates and "
            "raw_seqs/ for the motion-capture twins) and mano.root (the MANO hands that pose them)"
        )
    preds = [load_predictions(f) for f in find_prediction_folders(predictions_dir)]
    skipped = sorted({p.object for p in preds if p.object not in objects})
    if skipped:
        _log(f"[predictions] objects {skipped} are not in objects.names; their predictions are skipped")
    preds = [p for p in preds if p.object in objects]
    _log(f"[predictions] {len(preds)} prediction folders (sequence, camera) in {predictions_dir}")
    return preds


def _extract_predictions(stage, predictions, models, settings, arctic_root, seqs_dir) -> None:
    """Image-based references from the predictions and their motion-capture twins, per object
    ``arctic/predictions/{image,mocap}/test/<object>.json``, and the image-based poses' errors
    against the twins (``arctic/predictions/errors.json``, a ``references.noise`` preset)."""
    from src.assets.arctic import load_part_meshes
    from src.fileio import atomic_write_text
    from src.references.arctic import PartSurfaces, SequenceFormatError, analyse_sequence, load_sequence
    from src.references.predictions import pose_errors, read_misc, references_from_predictions
    from src.references.schema import save_references

    misc = read_misc(arctic_root)
    by_object: dict[str, tuple[list, list]] = {}
    surfaces, mocap = {}, {}
    progress = Progress(len(predictions), label="[predictions]")
    for k, pred in enumerate(predictions, 1):
        t = time.time()
        if pred.object not in surfaces:
            surfaces[pred.object] = PartSurfaces(load_part_meshes(arctic_root, pred.object), settings.surface_spacing)
        key = (pred.subject, pred.sequence)
        if key not in mocap:
            base = Path(seqs_dir) / pred.subject / pred.sequence
            paths = (Path(f"{base}.mano.npy"), Path(f"{base}.object.npy"))
            missing = [str(p) for p in paths if not p.is_file()]
            if missing:
                raise SequenceFormatError(
                    f"{pred.folder}: its motion-capture sequence {missing} is not there; the twins "
                    f"of its image-based references are made from it (arctic.seqs_dir)"
                )
            seq = load_sequence(pred.subject, pred.sequence, pred.object, *paths)
            mocap[key] = seq, analyse_sequence(seq, surfaces[pred.object], models, settings)
        seq, analysis = mocap[key]
        found = references_from_predictions(
            pred, seq, misc, seqs_dir, surfaces[pred.object], models, settings, mocap_analysis=analysis
        )
        image, twins = by_object.setdefault(pred.object, ([], []))
        image += found.image
        twins += found.mocap
        progress.update(k)
        progress.write(
            f"[predictions] ({k}/{len(predictions)}) {pred.folder.name}: {len(found.image)} image-based "
            f"references and their mocap twins ({time.time() - t:.1f} s) | {progress.summary()}"
        )
    progress.close()
    pairs = []
    for name, (image, twins) in sorted(by_object.items()):
        for source, refs in (("image", image), ("mocap", twins)):
            rel = f"arctic/predictions/{source}/test/{name}.json"
            if refs:
                save_references(stage.path(rel), refs)
            else:
                stage.removals.append(rel)  # a stale file from an earlier run would mislead
        pairs += list(zip(image, twins))
        _log(f"[predictions] {name}: {len(image)} image-based references, {len(twins)} mocap twins")
    if pairs:
        errors = {
            **pose_errors(pairs),
            "source": "image-based references against their mocap twins",
            "predictions": sorted({str(p.folder.parent) for p in predictions}),
        }
        atomic_write_text(stage.path("arctic/predictions/errors.json"), json.dumps(errors, indent=1) + "\n")
        _log(
            f"[predictions] errors against the twins over {errors['hands']} hands: wrist {errors['wrist_pos_std']:.3f} m, "
            f"{errors['wrist_rot_std']:.3f} rad, finger joints {min(errors['finger_joint_std']):.3f}-"
            f"{max(errors['finger_joint_std']):.3f} rad (per axis) -> references.noise=<out>/arctic/predictions/errors.json"
        )


def _log_finger_clipping(sequences, models) -> None:
    """Per hand: frames of the user's sequences whose finger joints lie outside the hand's limits."""
    import numpy as np

    from src.assets.finger_limits import clipping_summary
    from src.assets.hand import joint_names, open_hand_geometry
    from src.assets.mano_convention import mano_pose_to_joint_angles

    for side, model in models.items():
        poses = [seq.hands[side]["pose"] for seq in sequences]
        q = mano_pose_to_joint_angles(np.concatenate(poses), model.hands_mean) if poses else np.zeros((0, 45))
        geom = open_hand_geometry(side)  # the MANO hand has the open hand's limits
        summary = clipping_summary(side, q, geom.joint_lower[6:], geom.joint_upper[6:], joint_names(side)[6:])
        _log(f"[limits] before clipping, all frames: {summary}")


def _log_reference_clipping(refs) -> None:
    hands = [(side, r.provenance.get("clipped_dof", {}).get(side, 0)) for r in refs for side in r.hands]
    clipped = [n for _, n in hands if n]
    mean = sum(clipped) / len(clipped) if clipped else 0.0
    _log(
        f"[limits] after clipping, references: {len(clipped)} of {len(hands)} reference hands had finger DoF "
        f"outside the limits (mean {mean:.1f} DoF each), clipped into them"
    )


# --- the PhysX GPU library -------------------------------------------------------------------------
def prepare_physx_gpu(cfg: DictConfig) -> bool:
    """``physx_gpu_lib=<file>`` installs the library from a file, ``physx_gpu=true`` downloads it; False if neither."""
    from src.envs import physx_gpu

    source, fetch = cfg.physx_gpu_lib, cfg.physx_gpu
    if not isinstance(fetch, bool):
        raise ValueError(f"physx_gpu={fetch!r} must be true or false (true: download SAPIEN's PhysX GPU library)")
    if source is None and not fetch:
        return False
    lib = physx_gpu.library()
    if source is not None:
        _log(f"[physx_gpu] installed {source} -> {physx_gpu.install(source, lib)}")
    elif lib.present:
        _log(f"[physx_gpu] {lib.path} is already there; nothing to download")
    else:
        physx_gpu.fetch(lib, log=_log)
    return True


def run(cfg: DictConfig) -> None:
    arctic_given, mano_given = cfg.arctic.root is not None, cfg.mano.root is not None
    if cfg.get("hand") is not None and cfg.hand.name == "mano" and not mano_given:
        raise ValueError("hand=mano builds the MANO hand from your MANO files: pass mano.root=<dir with MANO_*.pkl>")
    physx_only = prepare_physx_gpu(cfg) and not (arctic_given or mano_given)
    shipped = cfg.shipped.enabled
    if shipped is None:
        shipped = not (arctic_given or mano_given or physx_only)
    if shipped:
        root = Path(cfg.shipped.root).expanduser() if cfg.shipped.root else REPO_ROOT / "assets"
        t = time.time()
        build_shipped(root, list(cfg.objects.names))
        _log(f"[shipped] done in {time.time() - t:.1f} s -> {root}")
    if physx_only:
        return
    if not arctic_given:
        _log("[arctic] skipped: arctic.root is null (pass arctic.root=<ARCTIC data dir with meta/ and raw_seqs/>)")
    if not mano_given:
        _log("[mano] skipped: mano.root is null (pass mano.root=<dir with MANO_RIGHT.pkl and MANO_LEFT.pkl>)")
    if arctic_given or mano_given:
        prepare_data(cfg)


@hydra_app("prepare", "prepare")
def main(cfg: DictConfig) -> None:
    run(cfg)


if __name__ == "__main__":
    main()
