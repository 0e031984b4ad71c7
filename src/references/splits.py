"""Deterministic train/test split of references (the paper: 65 % / 35 %, 488 / 257).

The split is by reference, not by subject, as in the official label files, and stratified by
(object, kind), so that every object keeps its grasp and articulation references in both sets
wherever it has at least two of a kind. Order of the input does not matter: references are sorted
by a stable key before a seeded shuffle.
"""

from __future__ import annotations

import hashlib

import numpy as np

from src.references.schema import Reference

TRAIN_FRACTION = 0.65


def _key(ref: Reference) -> tuple:
    p = ref.provenance
    return (ref.object, ref.kind, str(p.get("subject", "")), str(p.get("sequence", "")),
            int(p.get("frame", -1)), ref.name)


def _group_seed(seed: int, obj: str, kind: str) -> int:
    # Seeding each group on its own keeps one object's split unchanged when others are added.
    digest = hashlib.sha256(f"{seed}:{obj}:{kind}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def n_train(n: int, train_fraction: float = TRAIN_FRACTION) -> int:
    return int(np.floor(n * train_fraction + 0.5))


def split_references(refs: list[Reference], train_fraction: float = TRAIN_FRACTION, seed: int = 0
                     ) -> tuple[list[Reference], list[Reference]]:
    if not 0.0 < train_fraction <= 1.0:
        raise ValueError(f"train_fraction must be in (0, 1], got {train_fraction}")
    groups: dict[tuple[str, str], list[Reference]] = {}
    for r in sorted(refs, key=_key):
        groups.setdefault((r.object, r.kind), []).append(r)
    train, test = [], []
    for (obj, kind), members in sorted(groups.items()):
        order = np.random.default_rng(_group_seed(seed, obj, kind)).permutation(len(members))
        k = n_train(len(members), train_fraction)
        train += [members[i] for i in sorted(order[:k])]
        test += [members[i] for i in sorted(order[k:])]
    return train, test
