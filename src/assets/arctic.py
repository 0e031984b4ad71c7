"""Import ARCTIC object templates as articulated assets in the procedural objects' layout.

Input: ``<arctic root>/meta/object_vtemplates/<obj>/{top.obj, bottom.obj, ...}`` (mm, ARCTIC's
canonical frame: the part turns about (0, 0, -1) through the origin). Output:
``<out>/<obj>/{<obj>.urdf, bottom.obj, top.obj, <part>_hull_<k>.obj, meta.json}`` in metres, the
layout ``src.assets.registry.object_asset(name, "arctic")`` reads. ARCTIC's licence forbids
redistribution: the output belongs in the user's data folder, never in the repository.

Rest pose (``src.assets.arctic_rest``): as the object stands in the first frames of the user's
sequences when they are given, else on the largest flat face of the bottom mesh's convex hull.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from pathlib import Path

import numpy as np
import trimesh

from src.fileio import read_json
from src.assets.arctic_rest import (  # noqa: F401  (rest_rotation: re-exported API)
    object_sequence_files, rest_pose, rest_rotation, sequence_down_direction)
from src.assets.convex import decompose, is_convex
from src.assets.objects import COACD_PARAMS, dump_json, grasp_edge, write_mtl, write_obj
from src.assets.registry import PROCEDURAL_OBJECTS

GENERATOR_VERSION = 2  # 2: coloured visual meshes (materials.mtl); rest pose from the sequences
PAPER_OBJECTS = PROCEDURAL_OBJECTS  # SPEC §3: the eight objects of the paper
# (top, bottom) kg, ArtiGrasp's estimates (reference/artigrasp_dgrasp.md §8).
MASSES = {
    "box": (0.127, 0.964), "capsulemachine": (0.021, 1.048), "espressomachine": (0.0127, 1.893),
    "ketchup": (0.0056, 0.570), "laptop": (0.151, 0.905), "microwave": (0.076, 2.341),
    "mixer": (0.183, 0.590), "notebook": (0.100, 0.767), "phone": (0.040, 0.057), "waffleiron": (0.145, 1.068),
}
UPPER_LIMIT = {"espressomachine": 1.5, "ketchup": 2.5, "phone": 2.5}  # others: pi
DAMPING = {"espressomachine": 0.05, "ketchup": 0.05, "microwave": 0.05, "phone": 0.5}
DOORS = ("microwave",)
# Used only for objects without a mass in MASSES (scissors): a light solid, warned about.
FALLBACK_DENSITY = 300.0  # kg/m^3 of the hull volume
MM = 0.001
_LAYOUT = ("ARCTIC's meta/object_vtemplates/<obj>/ with top.obj and bottom.obj (mm; from meta.zip, "
           "arctic.is.tue.mpg.de)")


class ArcticInputError(ValueError):
    """Missing or malformed ARCTIC input; the message names the file and the expected layout."""


def resolve_root(arctic_root) -> Path:
    """The folder holding meta/ (and raw_seqs/); ARCTIC's own checkout layout is accepted too."""
    root = Path(arctic_root).expanduser()
    dirs = [root, root / "arctic_data" / "data", root / "data" / "arctic_data" / "data"]
    for d in dirs:
        if (d / "meta" / "object_vtemplates").is_dir():
            return d
    raise ArcticInputError(f"arctic.root={root}: {root / 'meta' / 'object_vtemplates'} not found; searched "
                           f"{', '.join(str(d / 'meta' / 'object_vtemplates') for d in dirs)}; expected {_LAYOUT}")


def template_dir(arctic_root, name: str) -> Path:
    return Path(arctic_root).expanduser() / "meta" / "object_vtemplates" / name


def check_template(arctic_root, name: str) -> Path:
    d = template_dir(arctic_root, name)
    if not d.is_dir():
        raise ArcticInputError(f"ARCTIC object {name!r}: template folder {d} not found; expected {_LAYOUT}")
    for f in ("top.obj", "bottom.obj"):
        if not (d / f).is_file():
            raise ArcticInputError(f"ARCTIC object {name!r}: {d / f} not found; expected {_LAYOUT}")
    return d


def load_part_meshes(arctic_root, name: str) -> dict[str, trimesh.Trimesh]:
    """{"top", "bottom"} -> mesh in metres, ARCTIC's canonical frame."""
    d = check_template(arctic_root, name)
    out = {}
    for part in ("top", "bottom"):
        path = d / f"{part}.obj"
        try:
            mesh = trimesh.load(path, force="mesh", process=False)
        except Exception as e:
            raise ArcticInputError(f"{path}: cannot be read as an OBJ mesh ({e}); expected {_LAYOUT}") from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise ArcticInputError(f"{path}: has no triangles; expected {_LAYOUT}")
        out[part] = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64) * MM, mesh.faces, process=True)
    _check_parts_json(d)
    return out


def _check_parts_json(d: Path) -> None:
    # parts.json labels mesh.obj's vertices; a count mismatch means a mixed-up or truncated download.
    parts, mesh = d / "parts.json", d / "mesh.obj"
    if not (parts.is_file() and mesh.is_file()):
        return
    labels = read_json(parts, ArcticInputError, "expected a list with one 0/1 per vertex of mesh.obj")
    n = len(trimesh.load(mesh, force="mesh", process=False).vertices)
    if not isinstance(labels, list) or len(labels) != n:
        got = len(labels) if isinstance(labels, list) else type(labels).__name__
        raise ArcticInputError(f"{parts}: expected a list of {n} labels (one per vertex of {mesh.name}), got {got}")


def watertight(mesh: trimesh.Trimesh, resolution: int = 64) -> trimesh.Trimesh:
    """A closed, consistently wound copy of ``mesh`` for CoACD (which runs without its own remesher).

    Small holes are filled; if that is not enough, the solid is rebuilt as a level set of its
    voxel occupancy (``resolution`` cells along the largest extent), closed by construction and
    simplified to half a cell.
    """
    m = mesh.copy()
    m.merge_vertices()
    m.update_faces(m.nondegenerate_faces())
    m.update_faces(m.unique_faces())
    trimesh.repair.fill_holes(m)
    trimesh.repair.fix_normals(m)
    if m.is_watertight and m.volume > 0:
        return m
    return _level_set(m, pitch=float(m.extents.max()) / resolution)


def _level_set(mesh: trimesh.Trimesh, pitch: float) -> trimesh.Trimesh:
    import manifold3d
    from scipy.ndimage import map_coordinates

    grid = mesh.voxelized(pitch).fill()
    occ = np.pad(grid.matrix.astype(np.float64), 2)
    origin = grid.transform[:3, 3] - 2 * pitch

    def sdf(x, y, z):
        idx = (np.array([[x], [y], [z]]) - origin[:, None]) / pitch
        return float(map_coordinates(occ, idx, order=1)[0]) - 0.5

    lo, hi = origin, origin + (np.array(occ.shape) - 1) * pitch
    solid = manifold3d.Manifold.level_set(sdf, [*lo, *hi], pitch).simplify(pitch / 2).to_mesh()
    out = trimesh.Trimesh(np.asarray(solid.vert_properties)[:, :3], np.asarray(solid.tri_verts), process=True)
    trimesh.repair.fix_normals(out)
    return out


def _hull_inertial(hulls: list[trimesh.Trimesh], mass: float):
    """COM and inertia about it of the hulls as one uniform solid (robust to non-watertight visuals)."""
    vols = np.array([h.volume for h in hulls])
    coms = np.array([h.center_mass for h in hulls])
    com = (vols[:, None] * coms).sum(0) / vols.sum()
    inertia = np.zeros((3, 3))
    for h, v, c in zip(hulls, vols, coms):
        m = mass * v / vols.sum()
        d = c - com
        inertia += h.moment_inertia * (m / h.mass) + m * (d @ d * np.eye(3) - np.outer(d, d))
    return com, inertia


def _derive_grasp_edge(top: trimesh.Trimesh, bottom: trimesh.Trimesh) -> dict | None:
    # The procedural convention (part toward -x from the hinge, overhanging the base's front face)
    # only sometimes holds for ARCTIC meshes; elsewhere "the lip" has no meaning, so it is omitted.
    c = top.centroid[:2]
    if np.linalg.norm(c) < 1e-6 or c[0] > -math.cos(math.radians(30)) * np.linalg.norm(c):
        return None
    if top.bounds[0, 0] > bottom.bounds[0, 0] - 0.005:
        return None
    try:
        return grasp_edge(top, bottom)
    except ValueError:
        return None


def _round_bounds(b) -> list[list[float]]:
    return [[round(float(v), 9) + 0.0 for v in row] for row in b]


def _g(x: float) -> str:
    v = float(f"{float(x):.9g}")
    return "0" if v == 0 else f"{v:.9g}"


def _link_xml(name, mass, com, i, hull_files) -> str:
    cols = "".join(f'    <collision name="{name}_hull_{k}">\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                   f'      <geometry><mesh filename="{f}"/></geometry>\n    </collision>\n'
                   for k, f in enumerate(hull_files))
    return (f'  <link name="{name}">\n    <inertial>\n'
            f'      <origin xyz="{_g(com[0])} {_g(com[1])} {_g(com[2])}" rpy="0 0 0"/>\n'
            f'      <mass value="{_g(mass)}"/>\n'
            f'      <inertia ixx="{_g(i[0, 0])}" ixy="{_g(i[0, 1])}" ixz="{_g(i[0, 2])}" '
            f'iyy="{_g(i[1, 1])}" iyz="{_g(i[1, 2])}" izz="{_g(i[2, 2])}"/>\n    </inertial>\n'
            f'    <visual>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
            f'      <geometry><mesh filename="{name}.obj"/></geometry>\n    </visual>\n{cols}  </link>\n')


def object_settings(name: str, masses: dict | None = None, limits: dict | None = None) -> dict:
    """Masses, limits, damping and part kind of one object, with config overrides applied."""
    over_m = dict((masses or {}).get(name) or {})
    top, bottom = MASSES.get(name, (None, None))
    top, bottom = over_m.get("top", top), over_m.get("bottom", bottom)
    lim = (limits or {}).get(name)
    lo, hi = (float(lim[0]), float(lim[1])) if lim is not None else (0.0, UPPER_LIMIT.get(name, math.pi))
    if not lo < hi:
        raise ValueError(f"limits for {name!r} must be [lower, upper] with lower < upper, got {[lo, hi]}")
    return {"top": top, "bottom": bottom, "limits": (lo, hi), "damping": DAMPING.get(name, 0.0),
            "part_kind": "door" if name in DOORS else "lid"}


def import_object(name: str, arctic_root, out_dir, cache_dir=None, masses: dict | None = None,
                  limits: dict | None = None, coacd: dict | None = None, rest_quats: dict | None = None,
                  seqs_dir=None) -> Path:
    """Write ``<out_dir>/<name>/`` from the ARCTIC template; return the URDF path.

    The rest orientation comes from ``rest_quats`` ({name: (w, x, y, z)}) if it names the object,
    else from how the object stands in the first frames of its sequences in ``seqs_dir``
    (``raw_seqs/<subject>/<name>_*.object.npy``), else from the largest-flat-face rule.
    """
    meshes = load_part_meshes(arctic_root, name)
    settings = object_settings(name, masses, limits)
    params = dict(COACD_PARAMS, **(coacd or {}))
    d = Path(out_dir) / name
    d.mkdir(parents=True, exist_ok=True)
    links, hull_counts = {}, {}
    for part in ("bottom", "top"):
        mesh = meshes[part]
        write_obj(d / f"{part}.obj", mesh, flat_normals=False, material="base" if part == "bottom" else "part",
                  smooth_normals=True)
        hulls = decompose(watertight(mesh), cache_dir=cache_dir, **params) if not is_convex(mesh) else [mesh]
        files = []
        for k, hull in enumerate(hulls):
            files.append(f"{part}_hull_{k}.obj")
            write_obj(d / files[-1], hull, flat_normals=False)
        mass = settings[part]
        if mass is None:
            mass = round(FALLBACK_DENSITY * sum(h.volume for h in hulls), 6)
            warnings.warn(f"{name}: no {part} mass in the ArtiGrasp table; using {mass} kg "
                          f"({FALLBACK_DENSITY} kg/m^3); set arctic.masses.{name}.{part} to override", stacklevel=2)
            settings[part] = mass
        hull_counts[part] = len(hulls)
        links[part] = (float(mass), *_hull_inertial(hulls, float(mass)), files)
    write_mtl(d, ("base", "part"))
    lo, hi = settings["limits"]
    urdf = d / f"{name}.urdf"
    urdf.write_text(
        '<?xml version="1.0"?>\n<!-- generated by src.assets.arctic from the ARCTIC template; '
        f'ARCTIC licence: do not redistribute -->\n<robot name="{name}">\n'
        + _link_xml("bottom", *links["bottom"]) + _link_xml("top", *links["top"])
        + '  <joint name="rotation" type="revolute">\n    <parent link="bottom"/>\n    <child link="top"/>\n'
        '    <origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 -1"/>\n'
        f'    <limit lower="{_g(lo)}" upper="{_g(hi)}" effort="100" velocity="20"/>\n'
        f'    <dynamics damping="{_g(settings["damping"])}" friction="0"/>\n  </joint>\n</robot>\n')
    configured = (rest_quats or {}).get(name)
    files = object_sequence_files(seqs_dir, name) if seqs_dir is not None and configured is None else []
    down, agree, at_rest = sequence_down_direction(files) if files else (None, 0, 0)
    q, z, r = rest_pose(meshes["bottom"], meshes["top"], configured, down)
    if configured is not None:
        method = "configured"
    elif down is not None:
        method = f"sequences: as it stands in the first frames of {agree} of {at_rest} sequences starting at rest"
    else:
        method = "largest flat face of the bottom hull down"
    both = np.vstack([meshes["bottom"].bounds, meshes["top"].bounds])
    meta = {
        "name": name, "source": "arctic", "urdf": urdf.name,
        "masses": {"top": float(settings["top"]), "bottom": float(settings["bottom"])},
        "limits": [lo, hi], "damping": settings["damping"], "part_kind": settings["part_kind"],
        "rest_pose": {"q": q, "z": z, "method": method},
        "hinge": {"axis": [0.0, 0.0, -1.0], "origin": [0.0, 0.0, 0.0]},
        "up_canonical": [round(float(v), 9) + 0.0 for v in r.T @ np.array([0.0, 0.0, 1.0])],
        "extent_closed": _round_bounds([both.min(axis=0), both.max(axis=0)]),
        "top_aabb": _round_bounds(meshes["top"].bounds), "bottom_aabb": _round_bounds(meshes["bottom"].bounds),
        "hull_counts": hull_counts, "coacd": params, "generator_version": GENERATOR_VERSION,
        "source_hash": _source_hash(template_dir(arctic_root, name), {**settings, "rest_q": q}, params),
    }
    edge = _derive_grasp_edge(meshes["top"], meshes["bottom"])
    if edge is not None:
        meta["grasp_edge"] = edge
    (d / "meta.json").write_text(dump_json(meta))
    return urdf


def _source_hash(d: Path, settings: dict, params: dict) -> str:
    h = hashlib.sha256()
    for f in ("top.obj", "bottom.obj"):
        h.update((d / f).read_bytes())
    h.update(json.dumps({"settings": settings, "coacd": params, "v": GENERATOR_VERSION}, sort_keys=True,
                        default=str).encode())
    return h.hexdigest()
