"""The MANO hand: the open hand's 51-DoF tree with joint positions and collision hulls from MANO.

Built at run time from the user's own ``MANO_RIGHT.pkl`` / ``MANO_LEFT.pkl`` (licence: never
commit the output). Mean shape, flat hand: joints = J_regressor · v_template; each link's collision
shape, and its skin-coloured visual, is the convex hull of the template vertices whose largest
skinning weight belongs to its joint. Joint names, order, axes, limits and frames are the open
hand's (``src.assets.hand``), so a MANO / ARCTIC pose drives either hand the same way; only the offsets between joint frames, the tip
offsets and the link shapes and masses differ.

This module also poses a MANO model (linear blend skinning without pose-corrective blend shapes),
which ARCTIC reference extraction uses for hand-object contacts.
"""

from __future__ import annotations

import argparse
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from src.assets import hand as open_hand
from src.assets.hand import (
    FINGERS,
    HandGeometry,
    check_side,
    contact_link_names,
    save_hand_geometry,
)
from src.assets.objects import write_mtl, write_obj

MANO_FILES = {"right": "MANO_RIGHT.pkl", "left": "MANO_LEFT.pkl"}
NUM_VERTICES = 778
NUM_JOINTS = 16
# MANO's kinematic tree: wrist, then index, middle, pinky, ring, thumb, three joints each.
MANO_PARENTS = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14)
# Fingertip vertices (the smplx / ARCTIC convention), in FINGERS order.
TIP_VERTICES = {"index": 320, "middle": 443, "pinky": 671, "ring": 554, "thumb": 744}
DEFAULT_TOTAL_MASS = 0.35  # kg, SPEC §2
_REQUIRED = {"v_template": (NUM_VERTICES, 3), "f": (None, 3), "J_regressor": (NUM_JOINTS, NUM_VERTICES),
             "weights": (NUM_VERTICES, NUM_JOINTS), "kintree_table": (2, NUM_JOINTS), "hands_mean": (45,)}
_LAYOUT = ("a MANO model pickle (mano_v1_2/models/MANO_{RIGHT,LEFT}.pkl from mano.is.tue.mpg.de) with "
           "v_template (778,3), f (F,3), J_regressor (16,778), weights (778,16), kintree_table (2,16), "
           "hands_mean (45,)")


class ManoModelError(ValueError):
    """A MANO pickle is missing, unreadable or malformed; the message names the file and the key."""


def link_of_joint(j: int, side: str) -> str:
    """MANO joint index -> the hand link it moves (0: palm, then the phalanges in MANO order)."""
    return contact_link_names(side)[j]


@dataclass(frozen=True, eq=False)
class ManoModel:
    side: str
    path: Path
    v_template: np.ndarray  # (778, 3) m
    faces: np.ndarray  # (F, 3)
    J_regressor: np.ndarray  # (16, 778), dense
    weights: np.ndarray  # (778, 16)
    hands_mean: np.ndarray  # (45,)
    shapedirs: np.ndarray | None = None  # (778, 3, B)

    def vertices(self, betas=None) -> np.ndarray:
        if betas is None or self.shapedirs is None:
            return self.v_template
        b = np.asarray(betas, dtype=np.float64).reshape(-1)[: self.shapedirs.shape[-1]]
        return self.v_template + self.shapedirs[..., : len(b)] @ b

    def joints(self, betas=None) -> np.ndarray:
        return self.J_regressor @ self.vertices(betas)

    @property
    def link_index(self) -> np.ndarray:
        """(778,) the joint (= link) each vertex is rigidly attached to for collision purposes."""
        return np.argmax(self.weights, axis=1)


class _NoChumpy(pickle.Unpickler):
    def __init__(self, f, path: Path):
        super().__init__(f, encoding="latin1")
        self._path = path

    def find_class(self, module, name):
        if module.split(".")[0] == "chumpy":
            try:
                return super().find_class(module, name)
            except ImportError:
                raise ManoModelError(
                    f"{self._path} stores chumpy objects, and chumpy is not installed. Either "
                    f"`pip install chumpy` (needs numpy < 1.24), or convert the file once where chumpy works: "
                    f"`python -m src.assets.mano_hand --convert {self._path} <plain.pkl>` and point mano.root "
                    f"at the converted MANO_RIGHT.pkl / MANO_LEFT.pkl"
                ) from None
        return super().find_class(module, name)


def _plain(value):
    """chumpy arrays and scipy sparse matrices -> numpy arrays."""
    if hasattr(value, "toarray"):
        return np.asarray(value.toarray())
    if hasattr(value, "r") and not isinstance(value, np.ndarray):  # chumpy.Ch
        return np.asarray(value.r)
    return value


def read_pickle(path) -> dict:
    path = Path(path).expanduser()
    if not path.is_file():
        raise ManoModelError(f"MANO file {path} not found; expected {_LAYOUT}")
    try:
        with open(path, "rb") as f:
            data = _NoChumpy(f, path).load()
    except ManoModelError:
        raise
    except Exception as e:  # pickle raises many types on garbage
        raise ManoModelError(f"{path}: cannot be read as a pickle ({type(e).__name__}: {e}); expected {_LAYOUT}") from None
    if not isinstance(data, dict):
        raise ManoModelError(f"{path}: expected a dict, got {type(data).__name__}; expected {_LAYOUT}")
    return data


def load_mano(path, side: str | None = None) -> ManoModel:
    path = Path(path).expanduser()
    if side is None:
        side = "left" if "LEFT" in path.name.upper() else "right"
    check_side(side)
    data = read_pickle(path)
    arrays = {}
    for key, shape in _REQUIRED.items():
        if key not in data:
            raise ManoModelError(f"{path}: missing key {key!r}; expected {_LAYOUT}")
        try:
            a = np.asarray(_plain(data[key]), dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ManoModelError(f"{path}: key {key!r} is not numeric ({e})") from None
        if a.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, a.shape)):
            want = "(" + ", ".join("F" if n is None else str(n) for n in shape) + ")"
            raise ManoModelError(f"{path}: key {key!r} has shape {a.shape}, expected {want}")
        arrays[key] = a
    # Row 0 holds the parents; MANO writes the root's as uint32 max.
    parents = arrays["kintree_table"][0].astype(np.int64)
    parents[0] = -1
    if tuple(parents) != MANO_PARENTS:
        raise ManoModelError(f"{path}: kintree_table parents {parents.tolist()} are not MANO's {list(MANO_PARENTS)}")
    shapedirs = None
    if "shapedirs" in data:
        s = np.asarray(_plain(data["shapedirs"]), dtype=np.float64)
        if s.ndim == 3 and s.shape[:2] == (NUM_VERTICES, 3):
            shapedirs = s
    w = arrays["weights"]
    if np.any(w.sum(axis=1) <= 0):
        raise ManoModelError(f"{path}: key 'weights' has vertices with no skinning weight")
    return ManoModel(side, path, arrays["v_template"], arrays["f"].astype(np.int64), arrays["J_regressor"],
                     w, arrays["hands_mean"], shapedirs)


def mano_search_dirs(root) -> list[Path]:
    """Where ``mano.root`` may hold the two pickles, in search order."""
    root = Path(root).expanduser()
    # mano_v1_2.zip unpacks to mano_v1_2/models/; ARCTIC's downloader puts the files in body_models/mano/.
    return [root, root / "models", root / "mano_v1_2" / "models", root / "mano"]


def mano_paths(root) -> dict[str, Path]:
    dirs = mano_search_dirs(root)
    for d in dirs:
        if all((d / f).is_file() for f in MANO_FILES.values()):
            return {s: d / f for s, f in MANO_FILES.items()}
    found = [str(d / f) for d in dirs for f in MANO_FILES.values() if (d / f).is_file()]
    also = f"; found only {', '.join(found)}" if found else ""
    raise ManoModelError(f"mano.root={dirs[0]}: no folder with both {' and '.join(MANO_FILES.values())} among "
                         f"{', '.join(str(d) for d in dirs)}{also}; expected {_LAYOUT}")


# --- posing ----------------------------------------------------------------------------------
def pose_mano(model: ManoModel, rot, pose45, trans, betas=None, vertices: bool = True, chunk: int = 256):
    """World joints (T, 16, 3) and optionally vertices (T, 778, 3) of a posed MANO hand.

    ``pose45`` is the absolute finger pose (add hands_mean to poses stored relative to it). The
    global rotation turns the hand about its root joint J0, and ``trans`` moves it, so the wrist
    joint is at J0 + trans. Approximation: no pose-corrective blend shapes (posedirs), which move
    the surface by a few millimetres at most in bent fingers.
    """
    rot, trans = np.asarray(rot, np.float64).reshape(-1, 3), np.asarray(trans, np.float64).reshape(-1, 3)
    pose = np.asarray(pose45, np.float64).reshape(len(rot), 15, 3)
    v = model.vertices(betas)
    J = model.J_regressor @ v
    n = len(rot)
    R = Rotation.from_rotvec(np.concatenate([rot[:, None], pose], 1).reshape(-1, 3)).as_matrix().reshape(n, 16, 3, 3)
    GR = np.empty((n, 16, 3, 3))
    Gt = np.empty((n, 16, 3))
    GR[:, 0], Gt[:, 0] = R[:, 0], J[0]
    for j in range(1, NUM_JOINTS):
        p = MANO_PARENTS[j]
        GR[:, j] = GR[:, p] @ R[:, j]
        Gt[:, j] = Gt[:, p] + GR[:, p] @ (J[j] - J[p])
    joints = Gt + trans[:, None]
    if not vertices:
        return joints, None
    offset = Gt - np.einsum("tjab,jb->tja", GR, J)  # x -> GR (x - J) + Gt
    out = np.empty((n, len(v), 3))
    for s in range(0, n, chunk):
        e = slice(s, s + chunk)
        m = np.einsum("vj,tjab->tvab", model.weights, GR[e])
        out[e] = np.einsum("tvab,vb->tva", m, v) + np.einsum("vj,tja->tva", model.weights, offset[e])
    return joints, out + trans[:, None]


# --- the hand ---------------------------------------------------------------------------------
def _hull(points: np.ndarray) -> trimesh.Trimesh:
    try:
        hull = trimesh.convex.convex_hull(points)
        if hull.volume > 1e-9:
            return hull
    except Exception:  # qhull: too few or coplanar points
        pass
    # A link with (almost) no vertices of its own still needs a tiny solid around its joint.
    c = points.mean(axis=0) if len(points) else np.zeros(3)
    return trimesh.creation.box(extents=(0.004, 0.004, 0.004), transform=trimesh.transformations.translation_matrix(c))


def _layout(model: ManoModel):
    """Joint offsets (15, 3), tip offsets (5, 3) and per-link hulls in each link's own frame."""
    J = model.joints()
    offsets = np.array([J[j] - J[MANO_PARENTS[j]] for j in range(1, NUM_JOINTS)])
    tips = np.array([model.v_template[TIP_VERTICES[f]] - J[3 + 3 * i] for i, f in enumerate(FINGERS)])
    owner = model.link_index
    hulls = {link_of_joint(j, model.side): _hull(model.v_template[owner == j] - J[j]) for j in range(NUM_JOINTS)}
    return J, offsets, tips, hulls


def mano_hand_geometry(model: ManoModel, total_mass: float = DEFAULT_TOTAL_MASS) -> HandGeometry:
    _, offsets, tips, hulls = _layout(model)
    ref = open_hand.open_hand_geometry(model.side)  # limits are the open hand's by design
    middle = FINGERS.index("middle")
    length = float(np.linalg.norm(offsets[3 * middle: 3 * middle + 3], axis=1).sum() + np.linalg.norm(tips[middle]))
    masses = dict(ref.link_masses)
    masses.update(_link_masses(hulls, total_mass))
    for a in (offsets, tips):
        a.setflags(write=False)
    return HandGeometry(model.side, length, ref.joint_lower, ref.joint_upper, offsets, tips, masses)


def _link_masses(hulls: dict, total_mass: float) -> dict[str, float]:
    vol = {k: float(h.volume) for k, h in hulls.items()}
    return {k: total_mass * v / sum(vol.values()) for k, v in vol.items()}


def build_mano_urdf(model: ManoModel, mesh_dir: str, total_mass: float = DEFAULT_TOTAL_MASS):
    """URDF text and the hull meshes it names (``{relative path: mesh}``)."""
    side = model.side
    _, offsets, tips, hulls = _layout(model)
    masses = _link_masses(hulls, total_mass)
    links, joints = open_hand._build(side, open_hand.DEFAULT_HAND_LENGTH)
    for jt in joints:
        if jt.name.endswith("_x") and jt.name[len(side) + 1:-2] in {f"{f}{k}" for f in FINGERS for k in (1, 2, 3)}:
            f, k = jt.name[len(side) + 1:-3], int(jt.name[-3])
            jt.origin = offsets[3 * FINGERS.index(f) + k - 1]
        elif jt.kind == "fixed":
            jt.origin = tips[FINGERS.index(jt.name[len(side) + 1:].split("_")[0])]
    child_joint = {j.child: j for j in joints}
    meshes = {}
    lines = ['<?xml version="1.0"?>',
             f"<!-- Generated by src/assets/mano_hand.py from {model.path.name}; MANO licence: do not redistribute. -->",
             f'<robot name="mano_{side}">']
    for link in links:
        if link.name in child_joint:
            lines += open_hand._joint_xml(child_joint[link.name])
        if link.name in hulls:
            rel = f"{mesh_dir}/{link.name}.obj"
            meshes[rel] = hulls[link.name]
            lines += _mesh_link_xml(link.name, masses[link.name], hulls[link.name], rel)
        else:
            lines += open_hand._link_xml(link)
    lines.append("</robot>")
    return "\n".join(lines) + "\n", meshes


def _mesh_link_xml(name: str, mass: float, hull: trimesh.Trimesh, rel: str) -> list[str]:
    num, vec = open_hand._num, open_hand._vec
    i = hull.moment_inertia * (mass / hull.mass)
    return [
        f'  <link name="{name}">', "    <inertial>",
        f'      <origin xyz="{vec(hull.center_mass)}" rpy="0 0 0"/>', f'      <mass value="{num(mass)}"/>',
        f'      <inertia ixx="{num(i[0, 0])}" ixy="{num(i[0, 1])}" ixz="{num(i[0, 2])}" '
        f'iyy="{num(i[1, 1])}" iyz="{num(i[1, 2])}" izz="{num(i[2, 2])}"/>',
        "    </inertial>",
        # The hull is the visual as well (skin-coloured through its materials.mtl; see src.assets.hand).
        f'    <visual name="{name}_hull">', '      <origin xyz="0 0 0" rpy="0 0 0"/>',
        f'      <geometry><mesh filename="{rel}"/></geometry>', "    </visual>",
        f'    <collision name="{name}_hull">', '      <origin xyz="0 0 0" rpy="0 0 0"/>',
        f'      <geometry><mesh filename="{rel}"/></geometry>', "    </collision>", "  </link>",
    ]


def write_mano_hands(mano_root, out_dir, total_mass: float = DEFAULT_TOTAL_MASS, log=print) -> list[Path]:
    """``<out_dir>/mano_<side>.urdf``, ``mano_<side>.geometry.json`` and ``mano_<side>/*.obj``."""
    out = Path(out_dir)
    paths = mano_paths(mano_root)
    models = {side: load_mano(p, side) for side, p in paths.items()}  # validate both before writing
    written = []
    for side, model in models.items():
        text, meshes = build_mano_urdf(model, f"mano_{side}", total_mass)
        (out / f"mano_{side}").mkdir(parents=True, exist_ok=True)
        for rel, mesh in meshes.items():
            write_obj(out / rel, mesh, flat_normals=True, material="skin")
        write_mtl(out / f"mano_{side}", ("skin",))
        urdf = out / f"mano_{side}.urdf"
        urdf.write_text(text)
        geom = save_hand_geometry(mano_hand_geometry(model, total_mass), out / f"mano_{side}.geometry.json")
        log(f"[mano] {side}: {paths[side]} -> {urdf.name}, {geom.name}, {len(meshes)} link hulls")
        written += [urdf, geom]
    return written


def convert_pickle(src, dst) -> Path:
    """Re-save a MANO pickle with plain numpy arrays (needs chumpy only for reading ``src``)."""
    data = read_pickle(src)
    plain = {k: _plain(v) for k, v in data.items()}
    dst = Path(dst).expanduser()
    dst.parent.mkdir(parents=True, exist_ok=True)
    with open(dst, "wb") as f:
        pickle.dump(plain, f, protocol=2)
    return dst


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m src.assets.mano_hand", description=__doc__.splitlines()[0])
    ap.add_argument("--convert", nargs=2, metavar=("SRC", "DST"), help="re-save a MANO pickle without chumpy")
    args = ap.parse_args(argv)
    if args.convert:
        print(convert_pickle(*args.convert))
    else:
        ap.error("build the hand with `python -m src.prepare mano.root=<dir>`; this module only converts pickles")


if __name__ == "__main__":
    main()
