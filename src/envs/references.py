"""References as batched tensors, indexed per env at reset."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from src.references.schema import Reference, load_references
from src.mdp.rotations import quat_to_matrix


class ReferenceBank:
    """All references of the env's objects for one task kind, as tensors per object.

    ``bank.sample(object_index (b,), generator)`` -> reference indices (b,) into the flat tables
    ``finger_q[side]`` (R, 45), ``wrist_pos_p[side]`` (R, 3), ``wrist_rot_p[side]`` (R, 3, 3),
    ``contacts[side]`` (R, 16) and ``active[side]`` (R,).
    """

    def __init__(self, object_names: Sequence[str], reference_dir: str | Path, kind: str, sides: Sequence[str]):
        self.object_names = list(dict.fromkeys(object_names))
        self.sides = tuple(sides)
        refs: list[Reference] = []
        owner: list[int] = []
        for oi, name in enumerate(self.object_names):
            path = Path(reference_dir) / f"{name}.json"
            usable = [r for r in load_references(path) if r.kind == kind and set(r.active_sides) <= set(self.sides)]
            if not usable:
                raise ValueError(
                    f"{path} has no {kind!r} reference for hands {list(self.sides)}; "
                    f"regenerate references with `python -m src.prepare` or choose other hands/objects"
                )
            refs += usable
            owner += [oi] * len(usable)
        self.references = refs
        self.owner = torch.tensor(owner)
        self.part = [r.part for r in refs]
        self.finger_q, self.wrist_pos_p, self.wrist_rot_p, self.contacts, self.active = {}, {}, {}, {}, {}
        for side in self.sides:
            hands = [r.hands.get(side) for r in refs]
            self.active[side] = torch.tensor([h is not None and h.active for h in hands])
            self.finger_q[side] = _stack([h.finger_q if h else [0.0] * 45 for h in hands])
            self.wrist_pos_p[side] = _stack([h.wrist_pos_p if h else [0.0] * 3 for h in hands])
            quats = _stack([h.wrist_quat_p if h else [1.0, 0, 0, 0] for h in hands])
            self.wrist_rot_p[side] = quat_to_matrix(quats)
            self.contacts[side] = _stack([h.contacts if h else [0.0] * 16 for h in hands])
        # Per object, the indices of its references, for uniform sampling per env.
        self._per_object = [torch.nonzero(self.owner == oi).flatten() for oi in range(len(self.object_names))]

    def object_index(self, name: str) -> int:
        return self.object_names.index(name)

    def sample(self, object_index: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        out = torch.empty(len(object_index), dtype=torch.long)
        for i, oi in enumerate(object_index.tolist()):
            choices = self._per_object[oi]
            out[i] = choices[torch.randint(len(choices), (1,), generator=generator)]
        return out

    def to(self, device) -> "ReferenceBank":
        for table in (self.finger_q, self.wrist_pos_p, self.wrist_rot_p, self.contacts, self.active):
            for side in table:
                table[side] = table[side].to(device)
        return self


def _stack(rows) -> torch.Tensor:
    return torch.as_tensor(np.asarray(rows, dtype=np.float32))


REPO_ROOT = Path(__file__).resolve().parents[2]


def default_reference_dir(object_source: str = "procedural") -> Path:
    """Where references for an object source live: shipped for procedural objects, user data for ARCTIC."""
    if object_source == "procedural":
        return REPO_ROOT / "assets" / "references" / "procedural"
    from src.assets.registry import arctic_root

    return arctic_root().parent / "references"
