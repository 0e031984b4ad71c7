"""Image-like pose errors on clean references (Table IV without image predictions).

``references.noise=<preset>`` perturbs every reference an env loads as an image-based estimator
would have got it wrong: each finger joint by its own spread, the wrist's position and rotation in
the part frame by theirs (Gaussian, per axis; finger angles then clipped to the hand's limits, as
extraction does). The perturbed files are written once per (files, preset, seed) into a cache
(``$ARTIGRASP_DATA/cache/references_noise/<key>/``; ``src.envs.references.configured_reference_dir``
points the env there) and read like any other references; each
records ``pose_source: noise:<preset>`` and the reference it was drawn from (``twin``), so a run's
``metrics.json`` says which references it scored and ``src.tables`` places it under Table IV.

A preset is a name from :data:`PRESETS` or the path of a JSON file with the same fields —
``python -m src.prepare arctic.predictions=<dir>`` writes one measured from the user's predictions
against their motion-capture twins (``arctic/predictions/errors.json``).

The contact flags are kept: they are the targets of the pose as it was recorded.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from src.fileio import atomic_write_text
from src.references.schema import Reference, load_references, save_references

NUM_FINGER_JOINTS = 15  # MANO order: index1-3, middle1-3, pinky1-3, ring1-3, thumb1-3


@dataclass(frozen=True)
class NoisePreset:
    """The spread (standard deviation, per axis) of an estimator's errors."""

    name: str
    source: str  # where the numbers come from
    finger_joint_std: tuple[float, ...]  # (15,) rad, per MANO finger joint, each of its 3 axes
    wrist_pos_std: float  # m, each axis of the wrist position in the part frame
    wrist_rot_std: float  # rad, each axis of the wrist's rotation error (rotation vector)

    def __post_init__(self):
        where = f"noise preset {self.name!r}"
        if len(self.finger_joint_std) != NUM_FINGER_JOINTS:
            raise ValueError(
                f"{where}: finger_joint_std needs {NUM_FINGER_JOINTS} values (MANO finger joints), "
                f"got {len(self.finger_joint_std)}"
            )
        values = [*self.finger_joint_std, self.wrist_pos_std, self.wrist_rot_std]
        if not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 for v in values):
            raise ValueError(f"{where}: finger_joint_std, wrist_pos_std and wrist_rot_std must be finite and >= 0")


#: Documented presets. The numbers of ``arcticnet_sf`` are an ASSUMPTION, not a measurement: the
#: per-joint errors of ArcticNet-SF in MANO's joint angles are not published (ARCTIC reports joint
#: positions: MPJPE, and hand-object relative root errors, MRRPE), and neither ARCTIC's nor
#: ArtiGrasp's papers could be read here for numbers. They are set to the order of magnitude of
#: monocular MANO regressors — 10 to 20 degrees per finger joint, growing toward the fingertips,
#: a few centimetres of hand-to-object translation, about 10 degrees of wrist rotation. Measure the
#: real ones with ``python -m src.prepare arctic.predictions=<dir>`` (its errors.json is a preset).
PRESETS: dict[str, NoisePreset] = {
    "arcticnet_sf": NoisePreset(
        name="arcticnet_sf",
        source="assumed (not measured): order of magnitude of monocular MANO regressors; see src/references/noise.py",
        finger_joint_std=(0.20, 0.25, 0.30) * 4 + (0.25, 0.30, 0.35),
        wrist_pos_std=0.02,
        wrist_rot_std=0.15,
    ),
}
FIELDS = ("finger_joint_std", "wrist_pos_std", "wrist_rot_std")


def resolve_preset(spec) -> NoisePreset:
    """A preset by name, or from a JSON file (``errors.json``) with :data:`FIELDS`."""
    spec = str(spec)
    if spec in PRESETS:
        return PRESETS[spec]
    path = Path(spec).expanduser()
    if path.suffix == ".json" and path.is_file():
        try:
            data = json.loads(path.read_text())
            return NoisePreset(
                name=path.stem,
                source=str(path),
                finger_joint_std=tuple(float(v) for v in data["finger_joint_std"]),
                wrist_pos_std=float(data["wrist_pos_std"]),
                wrist_rot_std=float(data["wrist_rot_std"]),
            )
        except (KeyError, TypeError, ValueError, json.JSONDecodeError) as e:
            raise ValueError(f"references.noise={spec}: the file needs numeric {list(FIELDS)} ({e})") from None
    raise ValueError(
        f"references.noise={spec!r} is unknown: choose a preset {sorted(PRESETS)}, or the path of a "
        f"JSON file with {list(FIELDS)} (python -m src.prepare arctic.predictions=<dir> writes "
        "arctic/predictions/errors.json)"
    )


def _seed(seed: int, preset: NoisePreset, name: str) -> int:
    # Per reference: one reference's draw does not change when others are added or reordered.
    digest = hashlib.sha256(f"{seed}:{preset.name}:{name}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


@lru_cache(maxsize=None)
def _finger_limits(side: str) -> tuple[np.ndarray, np.ndarray]:
    from src.assets.hand import open_hand_geometry

    geom = open_hand_geometry(side)  # the MANO hand has the open hand's limits
    return np.asarray(geom.joint_lower[6:]), np.asarray(geom.joint_upper[6:])


def perturb(ref: Reference, preset: NoisePreset, seed: int = 0) -> Reference:
    """``ref`` with ``preset``'s errors drawn for it (deterministic in seed, preset and name)."""
    rng = np.random.default_rng(_seed(seed, preset, ref.name))
    std_q = np.repeat(np.asarray(preset.finger_joint_std, np.float64), 3)
    hands = {}
    for side, hand in ref.hands.items():
        q = np.clip(np.asarray(hand.finger_q) + rng.normal(0.0, 1.0, 45) * std_q, *_finger_limits(side))
        pos = np.asarray(hand.wrist_pos_p) + rng.normal(0.0, preset.wrist_pos_std, 3)
        w, x, y, z = hand.wrist_quat_p
        rot = Rotation.from_rotvec(rng.normal(0.0, preset.wrist_rot_std, 3)) * Rotation.from_quat([x, y, z, w])
        x, y, z, w = rot.as_quat()
        quat = [w, x, y, z] if w >= 0 else [-w, -x, -y, -z]
        hands[side] = replace(hand, finger_q=q.tolist(), wrist_pos_p=pos.tolist(), wrist_quat_p=quat)
    provenance = {
        **ref.provenance,
        "pose_source": f"noise:{preset.name}",
        "twin": ref.name,
        "noise": {"preset": preset.name, "seed": int(seed), "source": preset.source},
    }
    return replace(ref, hands=hands, name=f"{ref.name}_noise_{preset.name}", provenance=provenance)


def default_cache() -> Path:
    base = os.environ.get("ARTIGRASP_DATA")
    return (Path(base) if base else Path.home() / ".artigrasp") / "cache" / "references_noise"


def noisy_reference_dir(sources: dict, split: str, preset_spec, seed: int = 0, cache=None) -> Path:
    """A reference dir holding ``<split>/<object>.json`` for every object -> reference file of
    ``sources``, perturbed by the preset.

    Written once per (source files, preset, seed): the folder name hashes all three, so a changed
    source file or preset gets a new folder, and runs with the same ones share it."""
    preset = resolve_preset(preset_spec)
    sources = {name: Path(path) for name, path in sources.items()}
    digest = hashlib.sha256(json.dumps([asdict(preset), int(seed), split]).encode())
    for name, path in sources.items():
        if not path.is_file():
            raise FileNotFoundError(
                f"references.noise={preset_spec}: reference file {path} does not exist "
                "(objects.reference_dir / objects.reference_split)"
            )
        digest.update(name.encode() + path.read_bytes())
    out = Path(cache or default_cache()) / f"{preset.name}-{digest.hexdigest()[:16]}"
    for name, path in sources.items():
        target = out / split / f"{name}.json"
        if not target.is_file():
            save_references(target, [perturb(r, preset, seed) for r in load_references(path)])
    if not (out / "noise.json").is_file():  # what the folder holds, for whoever finds it
        atomic_write_text(
            out / "noise.json",
            json.dumps(
                {
                    "preset": asdict(preset),
                    "seed": int(seed),
                    "split": split,
                    "sources": {n: str(p) for n, p in sources.items()},
                },
                indent=1,
            ),
        )
    return out
