"""Each object's articulation range: the target angles a task asks of it, kept inside what it reaches.

The paper draws every object's target angle ω̄ from one range (0.5-1.5 rad). Some of the procedural
mechanisms cannot be held there by a hand in the policy's action space: a lid past vertical falls
open, a light door slips off the fingertips (docs/references.md, the scripted controller). Each
object's meta.json may therefore carry ``articulation_range`` [lo, hi] (rad, inside ``limits``):
the opening angles its mechanism reaches under the scripted controller. With
``objects.per_object_range=true`` (the default) the task's values are kept in it by one rule:

- a single target angle (an evaluation trial's ω̄) outside the object's range is replaced by the
  nearest angle inside it (:func:`clip_angle`); inside, it is kept as it is;
- a range the task draws from (``task.target_angle_range``, the dynamic sequence's) has each end
  clipped the same way (:func:`clip_range`), and ω̄ ~ U(the clipped range) (:func:`map_draw` turns a
  draw from the task's range into one from the clipped range, so the random stream is the same).

An object without ``articulation_range`` (an imported ARCTIC object), or
``objects.per_object_range=false`` (the paper's setting), takes the task's values as they are.
Light: no torch at import; the functions work on floats and, elementwise, on tensors.
"""

from __future__ import annotations

from collections.abc import Iterable

#: an object's range (lo, hi) rad, or None: the task's values as they are
Range = tuple[float, float] | None


def clip_angle(angle: float, object_range: Range) -> float:
    """``angle`` if it lies in ``object_range``, else the nearest end of it."""
    if object_range is None:
        return float(angle)
    lo, hi = object_range
    return float(min(max(angle, lo), hi))


def clip_range(task_range: Iterable[float], object_range: Range) -> tuple[float, float]:
    """``task_range`` (lo, hi) with each end clipped into ``object_range`` (:func:`clip_angle`):
    their intersection where they overlap, else the object's end nearest the task's range."""
    lo, hi = (float(v) for v in task_range)
    return clip_angle(lo, object_range), clip_angle(hi, object_range)


def map_draw(drawn, task_range: Iterable[float], clipped_lo, clipped_hi):
    """A draw ``drawn`` ~ U(``task_range``) moved affinely onto U(clipped_lo, clipped_hi) (floats or
    tensors, elementwise): the same uniform variate, so a run's target stream keeps its seed."""
    lo, hi = (float(v) for v in task_range)
    fraction = (drawn - lo) / (hi - lo) if hi > lo else drawn * 0.0
    return clipped_lo + fraction * (clipped_hi - clipped_lo)


def object_ranges(names: Iterable[str], source: str = "procedural", per_object: bool = True) -> dict[str, Range]:
    """name -> the object's ``articulation_range`` (None: none, or ``per_object`` false)."""
    from src.assets.registry import object_asset  # reads meta.json; kept out of module import

    names = list(dict.fromkeys(names))
    if not per_object:
        return dict.fromkeys(names)
    return {name: object_asset(name, source).articulation_range for name in names}


def clipped_angles(angles: Iterable[float], object_range: Range) -> list[float]:
    """The protocol's target angles for one object: each clipped into its range (:func:`clip_angle`).
    Their number stays (a clipped angle repeats its end), so every object weighs the same in the
    protocol's means."""
    return [clip_angle(a, object_range) for a in angles]


def describe_clipping(name: str, angles: Iterable[float], object_range: Range) -> str | None:
    """A line saying which of ``angles`` an object's range moves, or None when it moves none."""
    moved = [(a, clip_angle(a, object_range)) for a in angles]
    moved = [(a, b) for a, b in moved if abs(a - b) > 1e-9]
    if not moved or object_range is None:
        return None
    lo, hi = object_range
    pairs = ", ".join(f"{a:g}->{b:g}" for a, b in moved)
    return (
        f"{name}: target angles outside its articulation range [{lo:g}, {hi:g}] rad are clipped ({pairs}); "
        "objects.per_object_range=false keeps them"
    )
