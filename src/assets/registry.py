"""Lookup of articulated object assets (URDF + meta.json) by name.

Kept free of heavy imports (no trimesh / coacd / sapien) because envs import
it on every start just to find files.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from src.fileio import read_json

REPO_ROOT = Path(__file__).resolve().parents[2]
PROCEDURAL_ROOT = REPO_ROOT / "assets" / "objects" / "procedural"

PROCEDURAL_OBJECTS = ("box", "espressomachine", "ketchup", "laptop", "microwave", "mixer", "notebook", "waffleiron")
# ARCTIC's full category list; the procedural set leaves out the three
# objects whose part is not a hinged lid/door we model (capsule machine,
# phone, scissors), but converted ARCTIC data may provide them.
ARCTIC_OBJECTS = (
    "box",
    "capsulemachine",
    "espressomachine",
    "ketchup",
    "laptop",
    "microwave",
    "mixer",
    "notebook",
    "phone",
    "scissors",
    "waffleiron",
)
SOURCES = {"procedural": PROCEDURAL_OBJECTS, "arctic": ARCTIC_OBJECTS}
REGENERATE_CMD = "python -m src.assets.objects"

# (dotted path, type) checked on load so a bad file fails here, by name,
# rather than deep inside an env reset.
_REQUIRED = (
    ("name", str),
    ("masses.top", (int, float)),
    ("masses.bottom", (int, float)),
    ("limits", list),
    ("rest_pose.q", list),
    ("rest_pose.z", (int, float)),
    ("hinge.axis", list),
    ("hinge.origin", list),
    ("part_kind", str),
)


class UnknownObjectError(KeyError, ValueError):
    """Raised for a name that is not in the requested source's object list."""

    def __str__(self) -> str:  # KeyError would repr() the message
        return str(self.args[0]) if self.args else ""


class MalformedMetaError(ValueError):
    pass


def arctic_root() -> Path:
    """``$ARTIGRASP_DATA/arctic/objects`` (default ``~/.artigrasp``)."""
    base = os.environ.get("ARTIGRASP_DATA")
    return (Path(base).expanduser() if base else Path.home() / ".artigrasp") / "arctic" / "objects"


def _get(meta: dict, dotted: str):
    cur = meta
    for part in dotted.split("."):
        if not isinstance(cur, dict) or part not in cur:
            raise KeyError(dotted)
        cur = cur[part]
    return cur


def validate_meta(meta: object, path: Path | str = "meta.json") -> dict:
    if not isinstance(meta, dict):
        raise MalformedMetaError(f"{path}: expected a JSON object, got {type(meta).__name__}")
    for key, typ in _REQUIRED:
        try:
            val = _get(meta, key)
        except KeyError:
            raise MalformedMetaError(f"{path}: missing key {key!r}") from None
        if not isinstance(val, typ) or isinstance(val, bool):
            raise MalformedMetaError(f"{path}: key {key!r} has wrong type {type(val).__name__}")
    for key, n in (("limits", 2), ("rest_pose.q", 4), ("hinge.axis", 3), ("hinge.origin", 3)):
        if len(_get(meta, key)) != n:
            raise MalformedMetaError(f"{path}: key {key!r} must have {n} entries")
    if meta["part_kind"] not in ("lid", "door"):
        raise MalformedMetaError(f"{path}: key 'part_kind' must be 'lid' or 'door', got {meta['part_kind']!r}")
    _validate_articulation_range(meta, path)
    return meta


def _validate_articulation_range(meta: dict, path: Path | str) -> None:
    """``articulation_range`` (optional): [lower, upper] rad inside ``limits``, lower < upper."""
    value = meta.get("articulation_range")
    if value is None:
        return
    key = "articulation_range"
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        raise MalformedMetaError(f"{path}: key {key!r} must be [lower, upper] in rad, got {value!r}")
    lo, hi = (float(v) for v in value)
    if not lo < hi:
        raise MalformedMetaError(f"{path}: key {key!r} must have lower < upper, got {value!r}")
    limit_lo, limit_hi = (float(v) for v in meta["limits"])
    if lo < limit_lo or hi > limit_hi:
        raise MalformedMetaError(
            f"{path}: key {key!r} {value!r} lies outside the joint's 'limits' {meta['limits']!r}; "
            "choose a range inside them"
        )


@dataclass(frozen=True)
class ObjectAsset:
    name: str
    urdf_path: Path
    meta: dict

    @property
    def root(self) -> Path:
        return self.urdf_path.parent

    @property
    def mass_top(self) -> float:
        return float(self.meta["masses"]["top"])

    @property
    def mass_bottom(self) -> float:
        return float(self.meta["masses"]["bottom"])

    @property
    def limits(self) -> tuple[float, float]:
        lo, hi = self.meta["limits"]
        return float(lo), float(hi)

    @property
    def articulation_range(self) -> tuple[float, float] | None:
        """The opening angles (rad) its mechanism reaches under the scripted controller, which the
        articulation targets are kept in (``src.assets.articulation_range``); None: not measured,
        the task's range as it is."""
        value = self.meta.get("articulation_range")
        return None if value is None else (float(value[0]), float(value[1]))

    @property
    def rest_quat_wxyz(self) -> tuple[float, float, float, float]:
        return tuple(float(v) for v in self.meta["rest_pose"]["q"])  # type: ignore[return-value]

    @property
    def rest_z(self) -> float:
        return float(self.meta["rest_pose"]["z"])

    @property
    def part_kind(self) -> str:
        return str(self.meta["part_kind"])

    @property
    def hinge_axis(self) -> tuple[float, float, float]:
        return tuple(float(v) for v in self.meta["hinge"]["axis"])  # type: ignore[return-value]


def object_dir(name: str, source: str = "procedural", root: Path | str | None = None) -> Path:
    if source not in SOURCES:
        raise ValueError(f"unknown object source {source!r}; known: {', '.join(SOURCES)}")
    known = SOURCES[source]
    if name not in known:
        raise UnknownObjectError(f"unknown {source} object {name!r}; known: {', '.join(known)}")
    if root is None:
        root = PROCEDURAL_ROOT if source == "procedural" else arctic_root()
    return Path(root) / name


def object_asset(name: str, source: str = "procedural", root: Path | str | None = None) -> ObjectAsset:
    """Find ``<root>/<name>/<name>.urdf`` and its ``meta.json``.

    ``root`` defaults to the committed procedural set, or for
    ``source="arctic"`` to :func:`arctic_root`.
    """
    d = object_dir(name, source, root)
    urdf = d / f"{name}.urdf"
    meta_path = d / "meta.json"
    if source == "procedural":
        hint = f"regenerate with `{REGENERATE_CMD}`" + (f" --out {Path(root)}" if root is not None else "")
    else:
        hint = f"convert the ARCTIC object into {d} (or set $ARTIGRASP_DATA)"
    for p in (urdf, meta_path):
        if not p.is_file():
            raise FileNotFoundError(f"object {name!r}: {p} not found; {hint}")
    meta = read_json(meta_path, MalformedMetaError, hint)
    validate_meta(meta, meta_path)
    return ObjectAsset(name=name, urdf_path=urdf, meta=meta)


def all_objects(source: str = "procedural", root: Path | str | None = None) -> list[ObjectAsset]:
    return [object_asset(n, source, root) for n in SOURCES[source]]
