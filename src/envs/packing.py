"""A tree of small tensors kept as views of a few buffers, so a compiled call takes a few inputs.

A compiled kernel's call costs about a microsecond per input tensor (each is checked and wrapped
on the way in), and flattening a nested dict of them costs as much again: for the ~30 tensors of
an env's episode that is more than the arithmetic the kernel does on them. :func:`pack_in_place`
moves every tensor of a tree onto one contiguous buffer per dtype, keeping the tensors themselves:
whoever holds one (``episode.target_angle``, ``episode.goals["right"]["finger_q"]``) still writes
into it in place, and the write lands in the buffer. The compiled function takes the buffers and
rebuilds the tree of views inside its graph with :meth:`PackLayout.unpack`, where a view costs
nothing.

What the buffers cannot see is a tensor *replaced* by a new one (``goals[side]["part"] = t``
rather than ``goals[side]["part"][:] = t``): :meth:`PackLayout.replaced` names such leaves.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

# torch's Python pytree, for its key paths (a replaced leaf is named): compiled, unpack runs once, in the trace.
from torch.utils import _pytree as pytree


@dataclass(frozen=True)
class Slot:
    """Where one tensor leaf lives: buffer ``buffer`` from element ``offset``, in ``shape``."""

    leaf: int  # index among the tree's flattened leaves
    buffer: int
    offset: int
    shape: torch.Size


@dataclass(frozen=True)
class PackLayout:
    """Where each tensor of a packed tree lives in its buffers (see :func:`pack_in_place`): the
    tree's structure, its tensor slots and its other leaves (None, numbers). Two trees of the same
    structure and shapes have equal layouts."""

    spec: pytree.TreeSpec
    slots: tuple[Slot, ...]
    constants: tuple

    def unpack(self, buffers: Sequence[torch.Tensor]):
        """The tree again, its tensors views of ``buffers`` (the packed buffers, or same-layout
        ones, e.g. a trace's inputs)."""
        values = list(self.constants)
        for s in self.slots:
            values[s.leaf] = buffers[s.buffer][s.offset : s.offset + s.shape.numel()].view(s.shape)
        return pytree.tree_unflatten(values, self.spec)

    def replaced(self, tree, buffers: Sequence[torch.Tensor]) -> list[str]:
        """Paths of ``tree``'s tensors (the packed tree as it is now) that are no longer views of
        ``buffers``: tensors someone assigned anew instead of writing into them."""
        paths, leaves = [], pytree.tree_flatten_with_path(tree)[0]
        for s in self.slots:
            path, t = leaves[s.leaf]
            buf = buffers[s.buffer]
            if not (
                isinstance(t, torch.Tensor)
                and t.dtype == buf.dtype
                and t.shape == s.shape
                and t.data_ptr() == buf.data_ptr() + s.offset * buf.element_size()
            ):
                paths.append(pytree.keystr(path))
        return paths


def pack_in_place(tree) -> tuple[PackLayout, tuple[torch.Tensor, ...]]:
    """Move every tensor leaf of ``tree`` onto one contiguous buffer per dtype, values kept:
    returns the layout and the buffers.

    The leaves stay the same Python objects (``Tensor.set_``), so every reference to them sees the
    move; a tensor appearing at several leaves is packed once. Tensors must not require grad.
    """
    leaves, spec = pytree.tree_flatten(tree)
    dtypes: list[torch.dtype] = []
    sizes: list[int] = []
    slots: list[Slot] = []
    first: dict[int, Slot] = {}  # id(tensor) -> its slot, for a tensor at several leaves
    device = None
    for i, t in enumerate(leaves):
        if not isinstance(t, torch.Tensor):
            continue
        if id(t) in first:
            s = first[id(t)]
            slots.append(Slot(i, s.buffer, s.offset, s.shape))
            continue
        if device is None:
            device = t.device
        elif t.device != device:
            raise ValueError(f"pack_in_place: tensors on {device} and {t.device}; a packed tree lives on one device")
        if t.dtype not in dtypes:
            dtypes.append(t.dtype)
            sizes.append(0)
        b = dtypes.index(t.dtype)
        first[id(t)] = slot = Slot(i, b, sizes[b], t.shape)
        slots.append(slot)
        sizes[b] += t.numel()
    buffers = tuple(torch.empty(n, dtype=d, device=device) for d, n in zip(dtypes, sizes))
    for s in first.values():
        t = leaves[s.leaf]
        view = buffers[s.buffer][s.offset : s.offset + s.shape.numel()]
        view.copy_(t.reshape(-1))
        t.set_(buffers[s.buffer].untyped_storage(), s.offset, s.shape)  # contiguous strides
    constants = tuple(None if isinstance(x, torch.Tensor) else x for x in leaves)
    return PackLayout(spec, tuple(slots), constants), buffers
