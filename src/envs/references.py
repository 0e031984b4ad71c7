"""References as batched tensors, indexed per env at reset (and mid-episode by the dynamic task)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from src.envs.state import PART_BASE, PART_TOP
from src.mdp.rotations import quat_to_matrix
from src.references.schema import Reference, load_references

SPLITS = ("train", "test")


def reference_file(reference_dir: str | Path, split: str, name: str) -> Path:
    """``<reference_dir>/<split>/<name>.json``; a flat ``<reference_dir>/<name>.json`` (no split
    folders, e.g. references a user wrote by hand) serves every split."""
    if split not in SPLITS:
        raise ValueError(f"objects.reference_split={split!r} is unknown; choose one of {list(SPLITS)}")
    root = Path(reference_dir)
    split_path = root / split / f"{name}.json"
    flat = root / f"{name}.json"
    if split_path.is_file() or not flat.is_file():
        return split_path
    return flat


def configured_reference_dir(cfg) -> str | None:
    """``objects.reference_dir``, or with ``references.noise`` set, the perturbed copy of its files
    (src.references.noise) for every object of ``objects.names`` (a run config's sections)."""
    base, noise = cfg.objects.reference_dir, cfg.references
    if noise.noise is None:
        return base
    from src.references.noise import noisy_reference_dir

    base = base or default_reference_dir(str(cfg.objects.source))
    split = str(cfg.objects.reference_split)
    sources = {name: reference_file(base, split, name) for name in dict.fromkeys(cfg.objects.names)}
    return str(noisy_reference_dir(sources, split, noise.noise, int(noise.noise_seed)))


def pose_source(ref: Reference) -> str:
    """Where a reference's poses came from: ``mocap``, ``mocap*`` (the motion-capture twin of an
    image-based reference, at its frame), ``image`` or ``noise:<preset>``. References that record
    none (the procedural objects' synthesized ones) are clean poses standing in for motion capture:
    ``mocap``."""
    source = str(ref.provenance.get("pose_source", "mocap"))
    return "mocap*" if source == "mocap" and ref.provenance.get("twin") else source


def reference_source(sources) -> str:
    """One name for the pose sources of a set of references (``image+mocap`` when mixed)."""
    names = sorted(set(sources))
    return "+".join(names) if names else "mocap"


def contact_parts_of(ref: Reference, side: str) -> list[float]:
    """Whose contacts count for ``side``, over (top, bottom): the part it acts on; a grasp, the whole object."""
    part = ref.hand_part(side)
    if ref.kind == "grasp":
        return [1.0, 1.0]
    return [1.0, 0.0] if part == "top" else [0.0, 1.0]


class ReferenceBank:
    """All references of the env's objects for the task's kinds, as tensors per object.

    ``bank.sample(object_index (b,), generator)`` -> reference indices (b,) into the flat tables
    ``finger_q[side]`` (R, 45), ``wrist_pos_p[side]`` (R, 3), ``wrist_rot_p[side]`` (R, 3, 3),
    ``contacts[side]`` (R, 16), ``active[side]`` (R,), ``part[side]`` (R,) (PART_TOP | PART_BASE),
    ``contact_parts[side]`` (R, 2), and ``is_grasp`` (R,).
    """

    def __init__(
        self,
        object_names: Sequence[str],
        reference_dir: str | Path,
        kinds: Sequence[str],
        sides: Sequence[str],
        split: str = "train",
    ):
        self.object_names = list(dict.fromkeys(object_names))
        self.sides = tuple(sides)
        self.kinds = tuple(kinds)
        self.split = split
        self.files: list[Path] = []
        refs: list[Reference] = []
        owner: list[int] = []
        for oi, name in enumerate(self.object_names):
            path = reference_file(reference_dir, split, name)
            self.files.append(path)
            usable = [
                r for r in load_references(path) if r.kind in self.kinds and set(r.active_sides) <= set(self.sides)
            ]
            if not usable:
                raise ValueError(
                    f"{path} has no {' or '.join(map(repr, self.kinds))} reference for hands {list(self.sides)}; "
                    f"regenerate references with `python -m src.prepare` or choose other hands/objects"
                )
            refs += usable
            owner += [oi] * len(usable)
        self.references = refs
        self.reference_source = reference_source(pose_source(r) for r in refs)  # metrics.json records it
        self.owner = torch.tensor(owner)
        self.is_grasp = torch.tensor([r.kind == "grasp" for r in refs])
        self.finger_q, self.wrist_pos_p, self.wrist_rot_p, self.contacts, self.active = {}, {}, {}, {}, {}
        self.part, self.contact_parts = {}, {}
        for side in self.sides:
            hands = [r.hands.get(side) for r in refs]
            self.active[side] = torch.tensor([h is not None and h.active for h in hands])
            self.finger_q[side] = _stack([h.finger_q if h else [0.0] * 45 for h in hands])
            self.wrist_pos_p[side] = _stack([h.wrist_pos_p if h else [0.0] * 3 for h in hands])
            quats = _stack([h.wrist_quat_p if h else [1.0, 0, 0, 0] for h in hands])
            self.wrist_rot_p[side] = quat_to_matrix(quats)
            self.contacts[side] = _stack([h.contacts if h else [0.0] * 16 for h in hands])
            self.part[side] = torch.tensor([PART_TOP if r.hand_part(side) == "top" else PART_BASE for r in refs])
            self.contact_parts[side] = _stack([contact_parts_of(r, side) for r in refs])
        # Per kind (None: any), a padded (objects, most) table of each object's reference indices,
        # moved with the other tables by to(); and, on the CPU, the objects that have none of that
        # kind, so sampling checks them without reading the device (no host sync at each reset).
        self._tables = {kind: self._index_table(kind) for kind in (None, *self.kinds)}
        self._missing = {
            kind: torch.nonzero(count == 0).flatten().tolist() for kind, (_, count) in self._tables.items()
        }

    def _index_table(self, kind: str | None) -> tuple[torch.Tensor, torch.Tensor]:
        per_object = [self.indices(kind, name) for name in self.object_names]
        count = torch.tensor([len(ix) for ix in per_object])
        table = torch.zeros(len(per_object), max(1, int(count.max())), dtype=torch.long)
        for oi, ix in enumerate(per_object):
            table[oi, : len(ix)] = torch.tensor(ix, dtype=torch.long)
        return table, count

    def object_index(self, name: str) -> int:
        return self.object_names.index(name)

    def indices(self, kind: str | None = None, object_name: str | None = None) -> list[int]:
        """Indices of the references of one kind and/or object (evaluation enumerates them)."""
        return [
            i
            for i, r in enumerate(self.references)
            if (kind is None or r.kind == kind) and (object_name is None or r.object == object_name)
        ]

    def sample(
        self, object_index: torch.Tensor, generator: torch.Generator | None = None, kind: str | None = None
    ) -> torch.Tensor:
        """A uniformly drawn reference (of ``kind``; None: any) of each env's object: (b,) -> (b,) on
        ``object_index``'s device (the tables must be there too: :meth:`to`).

        The uniform draws come from ``generator`` on its own device (the env's CPU generator: the
        same stream on every backend) and move to the tables; every other tensor is made on the
        tables' device, so this works under any default device (a CUDA env resets inside
        ``with torch.device("cuda")``).
        """
        table, count = self._tables[kind]
        count = count[object_index]
        if self._missing[kind]:
            absent = object_index[count == 0]
            if len(absent):
                missing = sorted({self.object_names[i] for i in absent.tolist()})
                raise ValueError(f"no {kind!r} reference for objects {missing} in {[str(f) for f in self.files]}")
        draw_device = generator.device if generator is not None else torch.device("cpu")
        u = torch.rand(len(object_index), generator=generator, device=draw_device).to(count.device)
        return table[object_index, (u * count).long().clamp_max(count - 1)]

    def to(self, device) -> ReferenceBank:
        for table in (
            self.finger_q,
            self.wrist_pos_p,
            self.wrist_rot_p,
            self.contacts,
            self.active,
            self.part,
            self.contact_parts,
        ):
            for side in table:
                table[side] = table[side].to(device)
        self.is_grasp = self.is_grasp.to(device)
        self.owner = self.owner.to(device)
        self._tables = {kind: (table.to(device), count.to(device)) for kind, (table, count) in self._tables.items()}
        return self


def _stack(rows) -> torch.Tensor:
    return torch.as_tensor(np.asarray(rows, dtype=np.float32))


REPO_ROOT = Path(__file__).resolve().parents[2]


def default_reference_dir(object_source: str = "procedural") -> Path:
    """The reference root of an object source (``<root>/{train,test}/<object>.json``): shipped for
    procedural objects, ``$ARTIGRASP_DATA/arctic/references`` (written by ``python -m src.prepare``) for ARCTIC."""
    if object_source == "procedural":
        return REPO_ROOT / "assets" / "references" / "procedural"
    from src.assets.registry import arctic_root

    return arctic_root().parent / "references"
