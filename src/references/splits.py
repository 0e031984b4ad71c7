"""Deterministic train/test split of references (the paper: 65 % / 35 %, 488 / 257).

The split is by reference, not by subject, as in the official label files, and stratified by
(object, kind) — or any other key (``strata``; the synthesised references also split by hand
set) — so that every object keeps its grasp and articulation references in both sets wherever
it has at least two of a kind. Order of the input does not matter: references are sorted
by a stable key before a seeded shuffle.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable

import numpy as np

from src.references.schema import Reference

TRAIN_FRACTION = 0.65


def _key(ref: Reference) -> tuple:
    p = ref.provenance
    return (
        ref.object,
        ref.kind,
        str(p.get("subject", "")),
        str(p.get("sequence", "")),
        int(p.get("frame", -1)),
        ref.name,
    )


def _group_seed(seed: int, *stratum: str) -> int:
    # Seeding each group on its own keeps one object's split unchanged when others are added.
    digest = hashlib.sha256(":".join((str(seed), *stratum)).encode()).digest()
    return int.from_bytes(digest[:8], "little")


def n_train(n: int, train_fraction: float = TRAIN_FRACTION) -> int:
    return int(np.floor(n * train_fraction + 0.5))


def object_kind_stratum(ref: Reference) -> tuple[str, ...]:
    """The default strata: object and kind (ARCTIC references)."""
    return (ref.object, ref.kind)


def procedural_stratum(ref: Reference) -> tuple[str, ...]:
    """Object, kind and hand set (right, left, both, or cooperative with the opening side), so that
    every hand set of a synthesised object has references in both splits where it has two."""
    sides = "+".join(ref.active_sides)
    holders = [s for s in ref.active_sides if ref.hand_part(s) != ref.part]
    return (ref.object, ref.kind, sides + ("/coop" if holders else ""))


def split_references(
    refs: list[Reference],
    train_fraction: float = TRAIN_FRACTION,
    seed: int = 0,
    strata: Callable[[Reference], tuple[str, ...]] = object_kind_stratum,
) -> tuple[list[Reference], list[Reference]]:
    if not 0.0 < train_fraction <= 1.0:
        raise ValueError(f"train_fraction must be in (0, 1], got {train_fraction}")
    groups: dict[tuple[str, ...], list[Reference]] = {}
    for r in sorted(refs, key=_key):
        groups.setdefault(strata(r), []).append(r)
    train, test = [], []
    for stratum, members in sorted(groups.items()):
        order = np.random.default_rng(_group_seed(seed, *stratum)).permutation(len(members))
        k = n_train(len(members), train_fraction)
        train += [members[i] for i in sorted(order[:k])]
        test += [members[i] for i in sorted(order[k:])]
    return train, test
