"""Procedural stand-ins for the eight ARCTIC articulated objects.

ARCTIC's meshes cannot be redistributed, so the default object set is built
here from boxes and cylinders with ARCTIC-like sizes and masses.  Each object
keeps ARCTIC's canonical frame, which the envs and references rely on:

* links ``bottom`` (root) and ``top``, one revolute joint ``rotation``;
* hinge = the z axis through the origin, joint axis (0, 0, -1), so a positive
  angle opens the part;
* closed, the part extends from the hinge toward -x and lies on the base's +y
  face (lids) or on the +y front face (the microwave door, "up" = +z).

The base is kept ``GAP`` away from the hinge in x and y: the part then never
touches the base anywhere in [0, pi] (it sweeps only the x>=0 or y>=0
quadrants) and does not start in penetration.

Every part reaches ``LIP`` past the base's front (-x) face so a hand can curl
its fingers under the free edge; that lip lies beyond the base in x, so it
adds no contact with the base either.  ``meta.json["grasp_edge"]`` describes
it for hand placement.

Regenerate with ``python -m src.assets.objects``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import re
import shutil
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from src.assets.convex import decompose, is_convex
from src.assets.registry import PROCEDURAL_OBJECTS, REPO_ROOT, UnknownObjectError

# Bump when the mesh/URDF writing changes so source_hash tells stale assets.
GENERATOR_VERSION = 3  # 3: visual meshes carry materials (materials.mtl)
GAP = 0.001  # m, clearance between part and base in the closed pose
# Overhang of the part's free edge past the base front: enough for the distal
# finger pads (~15 mm) to get under it with room to spare.
LIP = 0.025  # m
# Thinnest lip a fingertip can push on without slipping off its edge.
MIN_LIP_THICKNESS = 0.008  # m
DEFAULT_OUT = REPO_ROOT / "assets" / "objects" / "procedural"
# Shared by every out_dir: building into a scratch folder (tests) reuses the
# committed hulls instead of re-running CoACD.
DEFAULT_CACHE = DEFAULT_OUT / "_hull_cache"
COACD_PARAMS = {"threshold": 0.05, "max_hulls": 16, "seed": 0}

# Canonical -> world rotations at rest (columns = images of x_c, y_c, z_c).
# Lids: up (+y_c) -> +Z, front (-x_c) -> +X, hinge (z_c) -> +Y (horizontal).
R_LID = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
# Doors: front (+y_c) -> +X, up (+z_c) -> +Z, hinge vertical.
R_DOOR = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Shape:
    """One solid. ``size`` is the AABB extent; cylinders run along y.

    A ``"union"`` is the solid made of convex ``parts``; those parts are also
    its collision hulls, which is exact and needs no CoACD.
    """

    kind: str  # "box" | "open_box" (open at +y) | "cylinder" | "union"
    size: tuple[float, float, float]
    center: tuple[float, float, float]
    wall: float = 0.0
    sections: int = 32
    parts: tuple[Shape, ...] = ()


def box(lo, hi) -> Shape:
    """Axis-aligned box from its min and max corners."""
    # Rounded so float noise from summing dimensions stays out of source_hash.
    size = tuple(round(float(b - a), 9) + 0.0 for a, b in zip(lo, hi))
    center = tuple(round(float(a + b) / 2, 9) + 0.0 for a, b in zip(lo, hi))
    return Shape("box", size, center)


def union(*parts: Shape) -> Shape:
    lo = np.min([np.subtract(p.center, np.divide(p.size, 2)) for p in parts], axis=0)
    hi = np.max([np.add(p.center, np.divide(p.size, 2)) for p in parts], axis=0)
    return Shape("union", tuple(round(float(v), 9) + 0.0 for v in hi - lo),
                 tuple(round(float(v), 9) + 0.0 for v in (lo + hi) / 2), parts=parts)


@dataclass(frozen=True)
class ObjectSpec:
    name: str
    bottom: Shape
    top: Shape
    mass_top: float
    mass_bottom: float
    limits: tuple[float, float]
    part_kind: str = "lid"
    damping: float = 0.0
    notes: str = ""
    coacd: dict = field(default_factory=lambda: dict(COACD_PARAMS))

    def source_hash(self) -> str:
        payload = {"generator": GENERATOR_VERSION, "gap": GAP, "spec": asdict(self)}
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _lid(name, base, lid, m_top, m_bot, hi, damping=0.0, base_kind="box", wall=0.0, notes=""):
    """Base below the hinge (y<0, x<0), lid on its +y face, both centred in z.

    ``lid`` is (thickness, width); the length follows from the base so that
    the free edge overhangs the base front by ``LIP``.
    """
    bx, by, bz = base
    ty, tz = lid
    bottom = Shape(base_kind, base, (-GAP - bx / 2, -GAP - by / 2, 0.0), wall=wall)
    top = box((-(GAP + bx + LIP), 0.0, -tz / 2), (0.0, ty, tz / 2))
    return ObjectSpec(name, bottom, top, m_top, m_bot, (0.0, hi), "lid", damping, notes)


def _specs() -> dict[str, ObjectSpec]:
    pi = math.pi
    r, h = 0.035, 0.17
    cap_t, cap_w, tab_w = 0.015, 0.05, 0.03
    ketchup = ObjectSpec(
        "ketchup",
        # Bottle's back touches the hinge line (up to GAP); cap covers its top.
        bottom=Shape("cylinder", (2 * r, h, 2 * r), (-GAP - r, -GAP - h / 2, 0.0), sections=32),
        # Flip caps have a thumb tab, not a full-width overhang (that would
        # turn the cap into a 10 cm paddle).  The tab abuts the cap so the
        # two boxes are disjoint hulls.
        top=union(
            box((-0.07, 0.0, -cap_w / 2), (0.0, cap_t, cap_w / 2)),
            box((-(GAP + 2 * r + LIP), 0.0, -tab_w / 2), (-0.07, cap_t, tab_w / 2)),
        ),
        mass_top=0.0056, mass_bottom=0.570, limits=(0.0, 2.5), damping=0.05,
        notes="flip cap with a 30 mm wide tab overhanging the bottle",
    )
    d_depth, d_h, d_w = 0.28, 0.14, 0.24
    microwave = ObjectSpec(
        "microwave",
        bottom=Shape("box", (d_w, d_depth, d_h), (-GAP - d_w / 2, -GAP - d_depth / 2, 0.0)),
        # Door is 2 mm shorter than the body so at rest it clears the table
        # instead of dragging on it; its free side overhangs the body like a
        # handle flange.
        top=box((-(GAP + d_w + LIP), 0.0, -(d_h / 2 - GAP)), (0.0, 0.015, d_h / 2 - GAP)),
        mass_top=0.076, mass_bottom=2.341, limits=(0.0, pi), part_kind="door", damping=0.05,
        notes="door height 0.138 (body 0.14) so it clears the table; free side overhangs the body",
    )
    specs = [
        _lid("box", (0.25, 0.10, 0.34), (0.01, 0.34), 0.127, 0.964, pi,
             base_kind="open_box", wall=0.008),
        # The lever reaches over the whole top so its end can be gripped in
        # front of the machine.
        _lid("espressomachine", (0.22, 0.28, 0.18), (0.02, 0.10), 0.0127, 1.893, 1.5,
             damping=0.05, notes="lever lid from the back-top edge, overhanging the front"),
        ketchup,
        _lid("laptop", (0.22, 0.02, 0.32), (0.008, 0.32), 0.151, 0.905, pi),
        microwave,
        _lid("mixer", (0.20, 0.08, 0.20), (0.025, 0.20), 0.183, 0.590, pi),
        # Cover is 8 mm (a stiff board) rather than 4 mm so a finger can push its edge.
        _lid("notebook", (0.16, 0.012, 0.235), (0.008, 0.235), 0.100, 0.767, pi),
        _lid("waffleiron", (0.20, 0.04, 0.20), (0.03, 0.20), 0.145, 1.068, pi),
    ]
    out = {s.name: s for s in specs}
    assert tuple(out) == PROCEDURAL_OBJECTS, "spec table and registry disagree"
    return out


SPECS: dict[str, ObjectSpec] = _specs()

# The opening angles (rad) each mechanism is held at under the scripted controller (method=scripted,
# right hand, the test and train references: docs/references.md): the articulation targets are kept in them
# (src/assets/articulation_range.py). A task setting, not geometry: outside source_hash.
ARTICULATION_RANGES: dict[str, tuple[float, float]] = {
    "box": (0.5, 1.5),
    "espressomachine": (0.5, 0.9),  # the lever slips off the fingertips at 0.89
    "ketchup": (0.5, 1.4),  # one train reference stalls at 1.33; the others overshoot by up to 0.09
    "laptop": (0.5, 1.5),
    "microwave": (0.5, 0.75),  # the door slips off the fingertips at 0.75
    "mixer": (0.5, 1.3),  # from 1.4 the lid falls open (one train reference stalls at 1.07: its grasp)
    "notebook": (0.9, 1.2),  # below 0.9 the cover overshoots to about 0.9; from 1.25 it falls open
    "waffleiron": (0.5, 1.25),  # from 1.3 the lid falls open on one train reference, from 1.4 on all
}
assert tuple(ARTICULATION_RANGES) == PROCEDURAL_OBJECTS, "range table and registry disagree"


# --------------------------------------------------------------------------- meshes


def shape_mesh(s: Shape) -> trimesh.Trimesh:
    if s.kind == "box":
        m = trimesh.creation.box(extents=s.size)
    elif s.kind == "open_box":
        sx, sy, sz = s.size
        w = s.wall
        outer = trimesh.creation.box(extents=s.size)
        # The cutter pokes out of the top by one wall so no faces are coplanar
        # (coplanar faces are where booleans produce slivers).
        inner = trimesh.creation.box(extents=(sx - 2 * w, sy, sz - 2 * w))
        inner.apply_translation((0.0, w, 0.0))
        m = outer.difference(inner, engine="manifold")
    elif s.kind == "cylinder":
        m = trimesh.creation.cylinder(radius=s.size[0] / 2, height=s.size[1], sections=s.sections)
        m.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, (1, 0, 0)))
    elif s.kind == "union":
        # Parts are already placed; the union's own center is only its AABB's.
        m = trimesh.boolean.union([shape_mesh(p) for p in s.parts], engine="manifold")
    else:
        raise ValueError(f"unknown shape kind {s.kind!r}")
    if s.kind != "union":
        m.apply_translation(s.center)
    # Snap to 0.1 µm: the boolean engine works in float32 and rotations add
    # last-bit noise; both would otherwise leak into hashes and the files.
    m.vertices = np.round(m.vertices, 7) + 0.0
    return m


def _fmt(x: float) -> str:
    s = f"{float(x):.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def write_obj(path: Path, mesh: trimesh.Trimesh, flat_normals: bool, material: str | None = None,
              smooth_normals: bool = False) -> None:
    """Minimal OBJ: fixed precision so regenerated files are byte-identical.

    Visual meshes get one normal per face so boxes render with crisp edges
    (averaged vertex normals make an 8-vertex box look like a blob); round
    shapes (capsules) take ``smooth_normals``. ``material`` names a material of
    the ``materials.mtl`` beside the file (:func:`write_mtl`): a colour the
    renderer reads with the mesh, so the URDF needs no ``<material>``, whose
    loading would need a rendering device even where nothing is rendered.
    """
    path = Path(path)
    lines = [f"# {path.stem}: generated by src.assets.objects"]
    if material is not None:
        lines += [f"mtllib {MTL_FILE}", f"usemtl {material}"]
    lines += [f"v {_fmt(a)} {_fmt(b)} {_fmt(c)}" for a, b, c in mesh.vertices]
    if flat_normals:
        lines += [f"vn {_fmt(a)} {_fmt(b)} {_fmt(c)}" for a, b, c in mesh.face_normals]
        lines += [f"f {a + 1}//{i + 1} {b + 1}//{i + 1} {c + 1}//{i + 1}" for i, (a, b, c) in enumerate(mesh.faces)]
    elif smooth_normals:
        lines += [f"vn {_fmt(a)} {_fmt(b)} {_fmt(c)}" for a, b, c in mesh.vertex_normals]
        lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in mesh.faces]
    else:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path.write_text("\n".join(lines) + "\n")


MTL_FILE = "materials.mtl"
# Diffuse colours (linear RGB) of the visual meshes: a light wood base, a darker part so the
# articulation reads at a glance, and a skin tone for the hands.
MATERIALS = {"base": (0.72, 0.56, 0.38), "part": (0.35, 0.42, 0.55), "skin": (0.87, 0.66, 0.53)}


def write_mtl(folder: Path, names) -> Path:
    """``<folder>/materials.mtl`` with the named :data:`MATERIALS` (matte, opaque)."""
    lines = ["# generated by src.assets.objects"]
    for n in names:
        r, g, b = MATERIALS[n]
        lines += [f"newmtl {n}", f"Kd {_fmt(r)} {_fmt(g)} {_fmt(b)}", "Ks 0.05 0.05 0.05", "Ns 10", "d 1", ""]
    path = Path(folder) / MTL_FILE
    path.write_text("\n".join(lines))
    return path


def shape_hulls(s: Shape, mesh: trimesh.Trimesh, coacd_params: dict, cache_dir) -> list[trimesh.Trimesh]:
    if s.kind == "union" and all(is_convex(shape_mesh(p)) for p in s.parts):
        return [shape_mesh(p) for p in s.parts]
    return decompose(mesh, cache_dir=cache_dir, **coacd_params)


def grasp_edge(top: trimesh.Trimesh, bottom: trimesh.Trimesh) -> dict:
    """The lip: the part of ``top`` beyond the base's front face (x < base min x)."""
    front = float(bottom.bounds[0, 0])
    v = np.asarray(top.vertices, dtype=np.float64)
    # The clipped solid's bounds are those of the vertices beyond the plane
    # plus the points where edges cross it (trimesh's slicer needs shapely).
    a, b = v[top.edges_unique[:, 0]], v[top.edges_unique[:, 1]]
    cross = (a[:, 0] - front) * (b[:, 0] - front) < 0
    t = (front - a[cross, 0]) / (b[cross, 0] - a[cross, 0])
    pts = np.vstack([v[v[:, 0] <= front], a[cross] + t[:, None] * (b[cross] - a[cross])])
    if not (v[:, 0] < front).any():
        raise ValueError("part does not overhang the base front")
    (x0, y0, z0), (y1, z1) = pts.min(axis=0), pts.max(axis=0)[1:]
    r = lambda v: round(float(v), 9) + 0.0  # noqa: E731
    return {"x": r(x0), "y_outer": r(y1), "z_range": [r(z0), r(z1)], "thickness": r(y1 - y0)}


def inertial(mesh: trimesh.Trimesh, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """COM and inertia about the COM for a uniform solid of the given mass."""
    if not mesh.is_volume:
        raise ValueError("inertia needs a closed, consistently wound mesh")
    com = np.asarray(mesh.center_mass, dtype=np.float64)
    inertia = np.asarray(mesh.moment_inertia, dtype=np.float64) * (mass / mesh.mass)
    # Products of inertia that are zero by symmetry come out as ~1e-19;
    # writing them as 0 keeps the URDF readable and stable.
    inertia[np.abs(inertia) < 1e-12 * np.abs(inertia).max()] = 0.0
    return np.round(com, 9) + 0.0, inertia


def rest_pose(spec: ObjectSpec, bottom: trimesh.Trimesh) -> tuple[list[float], float]:
    rot = R_DOOR if spec.part_kind == "door" else R_LID
    x, y, z, w = Rotation.from_matrix(rot).as_quat()
    q = [float(v) for v in (w, x, y, z)]
    if q[0] < 0:  # canonical hemisphere so the stored value is unique
        q = [-v for v in q]
    zmin = float((bottom.vertices @ rot.T)[:, 2].min())
    return [round(v, 9) + 0.0 for v in q], round(-zmin, 9) + 0.0


def _aabb(mesh_or_bounds) -> list[list[float]]:
    b = mesh_or_bounds.bounds if hasattr(mesh_or_bounds, "bounds") else mesh_or_bounds
    return [[round(float(v), 9) + 0.0 for v in row] for row in b]


def dump_json(obj) -> str:
    """Indented JSON with number lists kept on one line (diffable, short)."""
    text = json.dumps(obj, indent=2)
    flat = re.sub(r"\[\s+([-0-9.e,\s]+?)\s+\]", lambda m: "[" + re.sub(r",\s+", ", ", m.group(1)) + "]", text)
    return flat + "\n"


# --------------------------------------------------------------------------- URDF


def _g(x: float) -> str:
    v = float(f"{float(x):.9g}")
    return "0" if v == 0 else f"{v:.9g}"


def _link_xml(name: str, mass: float, com, inertia, hull_files: list[str]) -> str:
    i = inertia
    cols = "\n".join(
        f'    <collision name="{name}_hull_{k}">\n'
        f'      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
        f'      <geometry><mesh filename="{f}"/></geometry>\n'
        f"    </collision>"
        for k, f in enumerate(hull_files)
    )
    return (
        f'  <link name="{name}">\n'
        f"    <inertial>\n"
        f'      <origin xyz="{_g(com[0])} {_g(com[1])} {_g(com[2])}" rpy="0 0 0"/>\n'
        f'      <mass value="{_g(mass)}"/>\n'
        f'      <inertia ixx="{_g(i[0, 0])}" ixy="{_g(i[0, 1])}" ixz="{_g(i[0, 2])}" '
        f'iyy="{_g(i[1, 1])}" iyz="{_g(i[1, 2])}" izz="{_g(i[2, 2])}"/>\n'
        f"    </inertial>\n"
        f"    <visual>\n"
        f'      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
        f'      <geometry><mesh filename="{name}.obj"/></geometry>\n'
        f"    </visual>\n"
        f"{cols}\n"
        f"  </link>\n"
    )


def urdf_text(spec: ObjectSpec, links: dict) -> str:
    lo, hi = spec.limits
    # Mesh paths are relative so the text does not depend on out_dir.
    return (
        '<?xml version="1.0"?>\n'
        f"<!-- generated by src.assets.objects; source_hash {spec.source_hash()[:16]} -->\n"
        f'<robot name="{spec.name}">\n'
        + _link_xml("bottom", spec.mass_bottom, *links["bottom"])
        + _link_xml("top", spec.mass_top, *links["top"])
        + '  <joint name="rotation" type="revolute">\n'
        '    <parent link="bottom"/>\n'
        '    <child link="top"/>\n'
        '    <origin xyz="0 0 0" rpy="0 0 0"/>\n'
        '    <axis xyz="0 0 -1"/>\n'
        f'    <limit lower="{_g(lo)}" upper="{_g(hi)}" effort="100" velocity="20"/>\n'
        f'    <dynamics damping="{_g(spec.damping)}" friction="0"/>\n'
        "  </joint>\n"
        "</robot>\n"
    )


# --------------------------------------------------------------------------- build


def build_object(name: str, out_dir: str | Path = DEFAULT_OUT, cache_dir: str | Path | None = DEFAULT_CACHE) -> Path:
    """Write ``<out_dir>/<name>/`` (URDF, meshes, hulls, meta.json); return the URDF path."""
    if name not in SPECS:
        raise UnknownObjectError(f"unknown procedural object {name!r}; known: {', '.join(SPECS)}")
    spec = SPECS[name]
    d = Path(out_dir) / name
    d.mkdir(parents=True, exist_ok=True)
    for stale in d.glob("*_hull_*.obj"):
        stale.unlink()

    meshes, links, hull_counts = {}, {}, {}
    for link, shape, mass in (("bottom", spec.bottom, spec.mass_bottom), ("top", spec.top, spec.mass_top)):
        mesh = shape_mesh(shape)
        meshes[link] = mesh
        write_obj(d / f"{link}.obj", mesh, flat_normals=True, material="base" if link == "bottom" else "part")
        hulls = shape_hulls(shape, mesh, spec.coacd, cache_dir)
        files = []
        for k, hull in enumerate(hulls):
            f = f"{link}_hull_{k}.obj"
            write_obj(d / f, hull, flat_normals=False)
            files.append(f)
        hull_counts[link] = len(hulls)
        links[link] = (*inertial(mesh, mass), files)

    write_mtl(d, ("base", "part"))
    urdf = d / f"{name}.urdf"
    urdf.write_text(urdf_text(spec, links))

    q, z = rest_pose(spec, meshes["bottom"])
    edge = grasp_edge(meshes["top"], meshes["bottom"])
    if edge["thickness"] < MIN_LIP_THICKNESS - 1e-9:
        raise ValueError(f"{name}: lip is {edge['thickness'] * 1e3:.1f} mm thick, below {MIN_LIP_THICKNESS * 1e3:.0f} mm")
    both = np.vstack([meshes["bottom"].bounds, meshes["top"].bounds])
    meta = {
        "name": name,
        "source": "procedural",
        "urdf": urdf.name,
        "masses": {"top": spec.mass_top, "bottom": spec.mass_bottom},
        "limits": [float(spec.limits[0]), float(spec.limits[1])],
        "articulation_range": [float(v) for v in ARTICULATION_RANGES[name]],
        "damping": spec.damping,
        "part_kind": spec.part_kind,
        "rest_pose": {"q": q, "z": z},
        "hinge": {"axis": [0.0, 0.0, -1.0], "origin": [0.0, 0.0, 0.0]},
        "up_canonical": [0.0, 0.0, 1.0] if spec.part_kind == "door" else [0.0, 1.0, 0.0],
        "extent_closed": _aabb(np.array([both.min(axis=0), both.max(axis=0)])),
        "top_aabb": _aabb(meshes["top"]),
        "bottom_aabb": _aabb(meshes["bottom"]),
        "grasp_edge": edge,
        "hull_counts": hull_counts,
        "coacd": spec.coacd,
        "notes": spec.notes,
        "generator_version": GENERATOR_VERSION,
        "source_hash": spec.source_hash(),
    }
    (d / "meta.json").write_text(dump_json(meta))
    return urdf


def build_all(out_dir: str | Path = DEFAULT_OUT, only: list[str] | None = None,
              cache_dir: str | Path | None = DEFAULT_CACHE) -> list[Path]:
    names = list(only) if only else list(SPECS)
    paths = []
    for n in names:
        p = build_object(n, out_dir, cache_dir=cache_dir)
        meta = json.loads((p.parent / "meta.json").read_text())
        hc = meta["hull_counts"]
        print(f"[objects] {n:16s} hulls bottom={hc['bottom']} top={hc['top']} "
              f"rest z={meta['rest_pose']['z']:.4f} -> {p}", flush=True)
        paths.append(p)
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(DEFAULT_OUT), help="output root (one folder per object)")
    ap.add_argument("--only", action="append", choices=list(SPECS), metavar="NAME",
                    help="build just this object (repeatable)")
    ap.add_argument("--cache", default=str(DEFAULT_CACHE), help="CoACD hull cache folder")
    ap.add_argument("--no-cache", action="store_true", help="recompute every decomposition")
    ap.add_argument("--clean", action="store_true", help="delete each object's folder first")
    args = ap.parse_args(argv)
    names = args.only or list(SPECS)
    if args.clean:
        for n in names:
            shutil.rmtree(Path(args.out) / n, ignore_errors=True)
    build_all(args.out, names, cache_dir=None if args.no_cache else args.cache)
    return 0


if __name__ == "__main__":
    sys.exit(main())
