"""Motion files as glTF 2.0 binaries (``.glb``) that a browser plays: ``python -m src.viz.export motion=<file.npz>``.

    python -m src.viz.export motion=outputs/generate/<time>/chain.npz       # -> chain.glb beside it
    python -m src.viz.export motion=<run dir>/motions out=<folder>           # every .npz under a folder
    python -m src.viz.export motion=<file.npz> objects.reference_dir=<dir>   # other keys: Hydra overrides

One self-contained file per motion: the hands' and the object's visual meshes (the URDFs'
``<visual>`` elements), one node per link that has a visual (the articulated part is its own
node), one animation track per link with a key at every step of the motion (100 Hz), the table,
and the targets as green wire-frame ghosts of the object: the goal base pose (``<object>/target_base``)
and the target angle (``<object>/target_angle``, the part opened to it on the goal base). A chained
sequence (``src.generate``'s ``chain.npz``) becomes one file with every object, each shown (a scale
track: 1, else 0) during its own segments only. ``python -m src.viz.serve`` and the docs' viewer
pages play these files; so does any glTF viewer.

Link poses come from replaying the motion's joint angles and object states into a CPU SAPIEN env
(``src.viz.replay``, as the keyframes and the video do; nothing is simulated), so they are the
simulator's own. SAPIEN's world is z-up and glTF's y-up: the root node ``world`` turns one into the
other and every other node is its child, posed in the simulator's world frame (metres, quaternions
in glTF's x, y, z, w order). The scene's ``extras.artigrasp`` holds the motion's step (``dt``), its
segments and stages (``src.generate``'s ``sequence.json`` layout) and a camera matching the env's
render camera.
"""

from __future__ import annotations

import functools
import json
import struct
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from src.eval.motion import Motion, load_motion, motion_files

#: z-up (SAPIEN) -> y-up (glTF): -90 degrees about x, as a glTF quaternion (x, y, z, w)
Z_UP_TO_Y_UP = (-float(np.sqrt(0.5)), 0.0, 0.0, float(np.sqrt(0.5)))
#: base colours (linear RGBA) where neither the URDF nor the mesh file gives one; the table is see-through
#: (hands pass through it, and start below it: src.envs.scene)
DEFAULT_COLOURS = {
    "hand": (0.87, 0.66, 0.53, 1.0),
    "top": (0.35, 0.42, 0.55, 1.0),
    "bottom": (0.72, 0.56, 0.38, 1.0),
    "table": (0.85, 0.85, 0.82, 0.6),
    "target": (0.10, 0.75, 0.30, 1.0),
}
#: faces meeting at more than this angle (rad) get separate normals (a box's edges stay sharp)
SMOOTH_ANGLE = np.radians(30.0)
#: edges of the target ghosts: where faces meet at more than this angle (rad), and open borders
GHOST_EDGE_ANGLE = np.radians(20.0)

FLOAT, UINT16, UINT32 = 5126, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
TRIANGLES, LINES = 4, 1


# --- visual meshes -------------------------------------------------------------------------------
@dataclass
class Part:
    """One visual's triangles in its link's frame: vertices and normals (V, 3), faces (F, 3), RGBA."""

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    colour: tuple


def _floats(text: str | None, count: int, default: float = 0.0) -> np.ndarray:
    values = [float(v) for v in text.split()] if text else [default] * count
    if len(values) != count:
        raise ValueError(f"expected {count} numbers, got {text!r}")
    return np.asarray(values)


def _origin_matrix(element) -> np.ndarray:
    """(4, 4) of a URDF ``<origin xyz rpy>`` (fixed-axis roll, pitch, yaw) or identity."""
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    if element is not None:
        m[:3, :3] = Rotation.from_euler("xyz", _floats(element.get("rpy"), 3)).as_matrix()
        m[:3, 3] = _floats(element.get("xyz"), 3)
    return m


def _geometry_mesh(geometry, root: Path, where: str):
    """The trimesh of one URDF ``<geometry>``."""
    import trimesh

    mesh = geometry.find("mesh")
    if mesh is not None:
        path = root / mesh.get("filename", "").removeprefix("file://")
        if not path.is_file():
            raise FileNotFoundError(f"{where}: visual mesh {path} does not exist")
        out = trimesh.load(path, force="mesh")
        if mesh.get("scale"):
            out.apply_scale(_floats(mesh.get("scale"), 3))
        return out
    if geometry.find("box") is not None:
        return trimesh.creation.box(extents=_floats(geometry.find("box").get("size"), 3))
    if geometry.find("sphere") is not None:
        return trimesh.creation.icosphere(subdivisions=2, radius=float(geometry.find("sphere").get("radius")))
    if geometry.find("cylinder") is not None:
        c = geometry.find("cylinder")
        return trimesh.creation.cylinder(radius=float(c.get("radius")), height=float(c.get("length")), sections=24)
    kinds = [child.tag for child in geometry]
    raise ValueError(f"{where}: visual geometry {kinds} is not exported; use a mesh, box, sphere or cylinder")


def _mesh_colour(mesh) -> tuple | None:
    """The diffuse colour an OBJ's material gives (trimesh reads the .mtl), as RGBA in 0..1."""
    material = getattr(mesh.visual, "material", None)
    colour = getattr(material, "main_color", None)
    if colour is None:
        return None
    return tuple(float(c) / 255.0 for c in np.asarray(colour, dtype=float)[:4])


def smooth_part(mesh, matrix: np.ndarray, colour: tuple) -> Part:
    """A mesh moved by ``matrix`` (4, 4), vertices split where faces meet at a sharp angle."""
    import trimesh

    mesh = mesh.copy()
    mesh.apply_transform(matrix)
    shaded = trimesh.graph.smooth_shade(mesh, angle=SMOOTH_ANGLE)
    return Part(
        np.asarray(shaded.vertices, dtype=np.float32),
        np.asarray(shaded.vertex_normals, dtype=np.float32),
        np.asarray(shaded.faces, dtype=np.uint32),
        colour,
    )


def urdf_visuals(urdf: str | Path, default_colour: tuple) -> dict[str, list[Part]]:
    """link name -> its visual parts (link frame) for every link of a URDF that has a visual (read
    once per file version: an evaluation exports many trials of the same hand and object)."""
    urdf = Path(urdf)
    return _urdf_visuals(urdf.resolve(), urdf.stat().st_mtime_ns if urdf.is_file() else 0, tuple(default_colour))


@functools.lru_cache(maxsize=32)
def _urdf_visuals(urdf: Path, mtime_ns: int, default_colour: tuple) -> dict[str, list[Part]]:
    try:
        robot = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as e:
        raise ValueError(f"{urdf}: not a readable URDF ({e})") from None
    named = {}
    for material in robot.findall("material"):
        if material.find("color") is not None:
            named[material.get("name")] = tuple(_floats(material.find("color").get("rgba"), 4))
    out: dict[str, list[Part]] = {}
    for link in robot.findall("link"):
        parts = []
        for i, visual in enumerate(link.findall("visual")):
            where = f"{urdf} link {link.get('name')!r} visual {i}"
            geometry = visual.find("geometry")
            if geometry is None:
                raise ValueError(f"{where}: has no <geometry>")
            mesh = _geometry_mesh(geometry, urdf.parent, where)
            material = visual.find("material")
            colour = None
            if material is not None:
                rgba = material.find("color")
                colour = tuple(_floats(rgba.get("rgba"), 4)) if rgba is not None else named.get(material.get("name"))
            parts.append(
                smooth_part(mesh, _origin_matrix(visual.find("origin")), colour or _mesh_colour(mesh) or default_colour)
            )
        if parts:
            out[link.get("name")] = parts
    return out


def feature_edges(parts: Sequence[Part]) -> tuple[np.ndarray, np.ndarray]:
    """The outline of parts (link frame) as line segments: vertices (V, 3), index pairs (E, 2)."""
    import trimesh

    vertices, edges = [], []
    offset = 0
    for part in parts:
        mesh = trimesh.Trimesh(part.vertices, part.faces, process=True)  # merge the split vertices again
        sharp = mesh.face_adjacency_edges[mesh.face_adjacency_angles > GHOST_EDGE_ANGLE]
        border = mesh.edges_sorted[trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)]
        edges.append(np.concatenate([sharp.reshape(-1, 2), border.reshape(-1, 2)]) + offset)
        vertices.append(np.asarray(mesh.vertices, dtype=np.float32))
        offset += len(mesh.vertices)
    return np.concatenate(vertices), np.concatenate(edges).astype(np.uint32)


# --- the glTF container ----------------------------------------------------------------------------
class GltfBuilder:
    """A glTF 2.0 document and its one binary buffer, written as a ``.glb``."""

    def __init__(self):
        self.doc = {
            "asset": {"version": "2.0", "generator": "artigrasp-ms src.viz.export"},
            "scene": 0,
            "scenes": [],
            "nodes": [],
            "meshes": [],
            "materials": [],
            "accessors": [],
            "bufferViews": [],
            "buffers": [],
            "animations": [],
        }
        self.data = bytearray()
        self._materials: dict[tuple, int] = {}

    def add(self, kind: str, item: dict) -> int:
        self.doc[kind].append(item)
        return len(self.doc[kind]) - 1

    def accessor(self, array: np.ndarray, kind: str, target: int | None = None, bounds: bool = False) -> int:
        """An accessor over a new buffer view holding ``array`` (float32, uint16 or uint32)."""
        array = np.ascontiguousarray(array)
        component = {np.dtype(np.float32): FLOAT, np.dtype(np.uint16): UINT16, np.dtype(np.uint32): UINT32}[array.dtype]
        self.data += b"\0" * (-len(self.data) % 4)  # every view starts on a 4-byte boundary
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": array.nbytes}
        if target is not None:
            view["target"] = target
        self.data += array.tobytes()
        rows = array.reshape(array.shape[0], -1)
        accessor = {
            "bufferView": self.add("bufferViews", view),
            "componentType": component,
            "count": int(rows.shape[0]),
            "type": kind,
        }
        if bounds:
            accessor["min"] = rows.min(0).tolist()
            accessor["max"] = rows.max(0).tolist()
        return self.add("accessors", accessor)

    def material(self, colour: Sequence[float], name: str, unlit: bool = False) -> int:
        key = (tuple(round(float(c), 4) for c in colour), unlit)
        if key not in self._materials:
            item = {
                "name": name,
                "pbrMetallicRoughness": {
                    "baseColorFactor": list(key[0]),
                    "metallicFactor": 0.0,
                    "roughnessFactor": 0.8,
                },
            }
            if key[0][3] < 1.0:
                item["alphaMode"] = "BLEND"
            if unlit:
                item["extensions"] = {"KHR_materials_unlit": {}}
                self.doc.setdefault("extensionsUsed", []).append("KHR_materials_unlit")
            self._materials[key] = self.add("materials", item)
        return self._materials[key]

    def triangle_mesh(self, parts: Sequence[Part], name: str) -> int:
        primitives = []
        for part in parts:
            primitives.append(
                {
                    "attributes": {
                        "POSITION": self.accessor(part.vertices, "VEC3", ARRAY_BUFFER, bounds=True),
                        "NORMAL": self.accessor(part.normals, "VEC3", ARRAY_BUFFER),
                    },
                    "indices": self.accessor(part.faces.reshape(-1).astype(np.uint32), "SCALAR", ELEMENT_ARRAY_BUFFER),
                    "material": self.material(part.colour, f"{name} material"),
                    "mode": TRIANGLES,
                }
            )
        return self.add("meshes", {"name": name, "primitives": primitives})

    def line_mesh(self, vertices: np.ndarray, edges: np.ndarray, colour: Sequence[float], name: str) -> int:
        primitive = {
            "attributes": {"POSITION": self.accessor(vertices, "VEC3", ARRAY_BUFFER, bounds=True)},
            "indices": self.accessor(edges.reshape(-1), "SCALAR", ELEMENT_ARRAY_BUFFER),
            "material": self.material(colour, f"{name} material", unlit=True),
            "mode": LINES,
        }
        return self.add("meshes", {"name": name, "primitives": [primitive]})

    def glb(self) -> bytes:
        if self.data:
            self.doc["buffers"] = [{"byteLength": len(self.data)}]
        doc = {k: v for k, v in self.doc.items() if v != []}
        if "extensionsUsed" in doc:
            doc["extensionsUsed"] = sorted(set(doc["extensionsUsed"]))
        text = json.dumps(doc, separators=(",", ":")).encode()
        text += b" " * (-len(text) % 4)
        data = bytes(self.data) + b"\0" * (-len(self.data) % 4)
        chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
        if data:
            chunks += struct.pack("<II", len(data), 0x004E4942) + data
        return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks


# --- link poses over a motion ----------------------------------------------------------------------
@dataclass
class Track:
    """A node's pose at every step: positions (T, 3), quaternions (T, 4, x y z w), shown (T,)."""

    position: np.ndarray
    rotation: np.ndarray
    shown: np.ndarray

    @classmethod
    def empty(cls, steps: int) -> Track:
        return cls(np.zeros((steps, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (steps, 1)), np.zeros(steps, dtype=bool))

    def set(self, step: int, pose) -> None:
        """Store a SAPIEN pose (quaternion w, x, y, z) at ``step``."""
        self.position[step] = pose.p
        w, x, y, z = pose.q
        self.rotation[step] = (x, y, z, w)
        self.shown[step] = True

    def filled(self) -> Track:
        """Steps where the node is hidden take the pose of the nearest step where it is shown (no
        flight across the scene between segments); quaternion signs made continuous (q and -q are
        one rotation, and interpolation between keys takes the short way only when they agree)."""
        shown = np.flatnonzero(self.shown)
        if shown.size == 0:
            return self
        nearest = shown[np.clip(np.searchsorted(shown, np.arange(len(self.shown))), 0, shown.size - 1)]
        before = shown[np.clip(np.searchsorted(shown, np.arange(len(self.shown))) - 1, 0, shown.size - 1)]
        steps = np.arange(len(self.shown))
        nearest = np.where(np.abs(before - steps) <= np.abs(nearest - steps), before, nearest)
        position, rotation = self.position[nearest], self.rotation[nearest]
        rotation = rotation / np.linalg.norm(rotation, axis=1, keepdims=True)
        flips = np.concatenate([[False], np.einsum("ij,ij->i", rotation[1:], rotation[:-1]) < 0])
        sign = np.where(np.logical_xor.accumulate(flips), -1.0, 1.0)
        return Track(position, rotation * sign[:, None], self.shown.copy())


def export_env(cfg, motion: Motion):
    """A one-sub-scene CPU env with the motion's hands and every object it shows (free base)."""
    from src.envs.factory import make_env
    from src.viz.replay import motion_segments, motion_sides

    names = tuple(dict.fromkeys(seg["object"] for seg in motion_segments(motion)))
    # CPU whatever the run's backend: poses are read from the one sub-scene, step by step.
    return make_env(cfg, motion_sides(motion), fix_base=False, objects=names, num_envs=1, sim_backend="physx_cpu")


def segment_target(motion: Motion, index: int, segments: Sequence[dict]) -> tuple[list, float] | None:
    """(target base pose (7), target angle) of segment ``index``: its own entries, else (a single
    trial, or the last segment of a chain, whose metadata the chain carries) the motion's."""
    own = motion.metadata.get("segments") or []
    raw = own[index] if index < len(own) else {}
    if "target_base_pose" in raw and "target_angle" in raw:
        return list(raw["target_base_pose"]), float(raw["target_angle"])
    if index == len(segments) - 1:
        return list(motion.metadata["target_base_pose"]), float(motion.metadata["target_angle"])
    return None  # an older chain file without per-segment targets: no ghost rather than a wrong one


def motion_tracks(env, motion: Motion, hand_links: Sequence[str]) -> tuple[dict[str, Track], dict[str, str]]:
    """Replay the motion into ``env``: node name -> Track, node name -> kind (``hand``; ``bottom``,
    ``top``: the object's links; ``target_bottom``, ``target_top``: their ghosts at the target), for
    the hand links named and every object link."""
    import sapien
    import torch

    from src.viz.replay import apply_frame, motion_segments, prepare_segment

    steps = motion.num_steps
    tracks: dict[str, Track] = {}
    kinds: dict[str, str] = {}

    def track(name: str, kind: str) -> Track:
        if name not in tracks:
            tracks[name], kinds[name] = Track.empty(steps), kind
        return tracks[name]

    segments = motion_segments(motion)
    for index, segment in enumerate(segments):
        roots = prepare_segment(env, segment)
        name = segment["object"]
        hands = [
            (link.name, link._objs[0])
            for side in env.sides
            for link in env.hand_agents[side].robot.links
            if link.name in hand_links
        ]
        object_links = [(f"{name}/{link.name}", link.name, link._objs[0]) for link in env.obj.links]
        first, count = int(segment["start_step"]), int(segment["steps"])
        target = segment_target(motion, index, segments)
        ghosts = []
        if target is not None:
            pose, angle = target
            env.obj.set_root_pose(sapien.Pose(p=pose[:3], q=pose[3:7]))
            env.obj.set_qpos(torch.tensor([[angle]]))
            ghosts = [
                (f"{name}/target_{'base' if part == 'bottom' else 'angle'}", part, component.entity_pose)
                for node, part, component in object_links
            ]
        for step in range(first, first + count):
            apply_frame(env, motion, step, roots)
            for link_name, component in hands:
                track(link_name, "hand").set(step, component.entity_pose)
            for node, part, component in object_links:
                track(node, part).set(step, component.entity_pose)
            for node, part, pose in ghosts:
                track(node, f"target_{part}").set(step, pose)
    return {k: t.filled() for k, t in tracks.items()}, kinds


# --- the file --------------------------------------------------------------------------------------
def y_up(point: Sequence[float]) -> list[float]:
    x, y, z = (float(v) for v in point)
    return [x, z, -y]


def scene_extras(motion: Motion, source: str) -> dict:
    """What a viewer shows beside the model: step, segments and stages, a camera (glTF frame)."""
    from src.envs.cameras import RENDER_EYE_W, TARGET_W
    from src.viz.replay import motion_segments

    meta = motion.metadata
    dt = float(np.median(np.diff(motion.time))) if motion.num_steps > 1 else 0.01
    segments = [
        {
            "object": s["object"],
            "start_step": int(s["start_step"]),
            "steps": int(s["steps"]),
            **({"stage_steps": s["stage_steps"]} if s.get("stage_steps") else {}),
        }
        for s in motion_segments(motion)
    ]
    return {
        "source": source,
        "protocol": meta.get("protocol"),
        "method": meta.get("method"),
        "dt": dt,
        "steps": motion.num_steps,
        "duration": float(motion.time[-1] - motion.time[0]),
        "segments": segments,
        "camera": {"eye": y_up(RENDER_EYE_W), "target": y_up(TARGET_W)},
    }


def build_glb(env, motion: Motion, source: str = "") -> bytes:
    """The ``.glb`` bytes of a motion replayed in ``env`` (see the module docstring)."""
    from src.envs.scene import TABLE_HALF_SIZE

    hand_visuals: dict[str, list[Part]] = {}
    for side in env.sides:
        hand_visuals.update(urdf_visuals(env.hand_urdfs[side], DEFAULT_COLOURS["hand"]))
    # the links of the joint chain without a visual (its intermediate frames) have nothing to draw
    tracks, kinds = motion_tracks(env, motion, set(hand_visuals))
    object_visuals = {
        name: urdf_visuals(env.assets[name].urdf_path, DEFAULT_COLOURS["bottom"])
        for name in dict.fromkeys(n.partition("/")[0] for n, k in kinds.items() if k != "hand")
    }

    gltf = GltfBuilder()
    children = []
    table = gltf.triangle_mesh([smooth_part(_box(TABLE_HALF_SIZE), np.eye(4), DEFAULT_COLOURS["table"])], "table")
    table_pose = env.table._objs[0].pose
    children.append(
        gltf.add("nodes", {"name": "table", "mesh": table, "translation": [float(v) for v in table_pose.p]})
    )
    times = (np.asarray(motion.time, dtype=np.float64) - float(motion.time[0])).astype(np.float32)
    time_accessor = gltf.accessor(times, "SCALAR", bounds=True)
    channels, samplers = [], []

    def animate(node: int, path: str, values: np.ndarray, interpolation: str = "LINEAR") -> None:
        output = gltf.accessor(
            values.astype(np.float32), {"translation": "VEC3", "rotation": "VEC4", "scale": "VEC3"}[path]
        )
        samplers.append({"input": time_accessor, "output": output, "interpolation": interpolation})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})

    links = []
    for name, kind in kinds.items():
        track = tracks[name]
        if kind == "hand":
            mesh = gltf.triangle_mesh(hand_visuals[name], name)
        else:
            obj, _, part = name.partition("/")
            link = part if kind in ("top", "bottom") else kind.removeprefix("target_")
            parts = object_visuals[obj].get(link)
            if parts is None:
                mesh = None
            elif kind.startswith("target"):
                mesh = gltf.line_mesh(*feature_edges(parts), DEFAULT_COLOURS["target"], name)
            else:
                mesh = gltf.triangle_mesh(parts, name)
        if mesh is None:
            continue  # an object link without a visual
        node = {
            "name": name,
            "mesh": mesh,
            "translation": track.position[0].tolist(),
            "rotation": track.rotation[0].tolist(),
        }
        if not track.shown.all():
            node["scale"] = [0.0, 0.0, 0.0] if not track.shown[0] else [1.0, 1.0, 1.0]
        index = gltf.add("nodes", node)
        children.append(index)
        moving = (
            kind in ("hand", "top", "bottom")
            or np.ptp(track.position, axis=0).max() > 0
            or np.ptp(track.rotation, axis=0).max() > 0
        )
        if moving:  # every link is animated; a target ghost only where its segments' targets differ
            animate(index, "translation", track.position)
            animate(index, "rotation", track.rotation)
        if not track.shown.all():
            animate(index, "scale", np.repeat(track.shown[:, None].astype(np.float32), 3, axis=1), "STEP")
        if kind in ("hand", "top", "bottom"):
            links.append(name)
    world = gltf.add("nodes", {"name": "world", "rotation": list(Z_UP_TO_Y_UP), "children": children})
    extras = {**scene_extras(motion, source), "links": links}
    gltf.add("scenes", {"name": Path(source).stem or "motion", "nodes": [world], "extras": {"artigrasp": extras}})
    gltf.add("animations", {"name": "motion", "channels": channels, "samplers": samplers})
    return gltf.glb()


def _box(half_size: Sequence[float]):
    import trimesh

    return trimesh.creation.box(extents=2 * np.asarray(half_size, dtype=float))


def export_motions(cfg, items: Iterable[tuple[Motion, str | Path, str | Path]]) -> list[Path]:
    """Write one ``.glb`` per (motion, output path, source name); motions with the same hands and
    objects share one env (consecutive ones: an evaluation's trials)."""
    from src.fileio import atomic_write
    from src.viz.replay import motion_segments, motion_sides

    written, env, key = [], None, None
    try:
        for motion, out, source in items:
            want = (tuple(motion_sides(motion)), tuple(dict.fromkeys(s["object"] for s in motion_segments(motion))))
            if want != key:
                if env is not None:
                    env.close()
                env, key = export_env(cfg, motion), want
            data = build_glb(env, motion, str(source))

            def write(tmp: str, data=data) -> None:
                Path(tmp).write_bytes(data)

            written.append(atomic_write(Path(out), write))
    finally:
        if env is not None:
            env.close()
    return written


def export_motion(cfg, motion: Motion, out: str | Path, source: str = "") -> Path:
    """One motion -> one ``.glb`` at ``out``."""
    return export_motions(cfg, [(motion, out, source or Path(out).with_suffix(".npz").name)])[0]


def export_trials(cfg, paths: Sequence[str | Path]) -> list[Path]:
    """An evaluation's ``<trial>.glb`` beside each saved ``<trial>.npz``. The scores are written by
    then: a trial that cannot be replayed (its reference gone from the config's reference dir)
    costs its picture, not the evaluation, and the line printed says why."""
    try:
        written = export_motion_files(cfg, paths)
    except (ValueError, OSError) as e:
        print(f"[eval] no .glb files for the saved motions: {e}", flush=True)
        return []
    if written:
        print(
            f"[eval] {len(written)} .glb files for the browser viewer beside the motion files "
            f"(python -m src.viz.serve {written[0].parents[1]})",
            flush=True,
        )
    return written


def export_motion_files(cfg, paths: Sequence[str | Path], out: str | Path | None = None) -> list[Path]:
    """``<name>.glb`` of each motion file: beside it, or (``out``) in that folder."""
    paths = [Path(p) for p in paths]
    targets = [(Path(out) / p.with_suffix(".glb").name if out else p.with_suffix(".glb")) for p in paths]
    return export_motions(cfg, ((load_motion(p), t, p.name) for p, t in zip(paths, targets)))


def write_examples(out: str | Path) -> list[Path]:
    """The docs' viewer examples, made here on the CPU (about a minute): a PD+IK articulation trial
    on the box (``articulate_box.glb``) and the composed sequence on the box (``sequence_box.glb``
    with its ``sequence_box.json``), right hand, as the pages' figures (``src.viz.figures``)."""
    import shutil
    import tempfile

    from src.cli import compose
    from src.fileio import atomic_write_text
    from src.viz.commands import box_sequence, pd_ik_motion

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        trial = pd_ik_motion("articulate", work)
        cfg = compose("generate", ["task.hands=[right]"])
        written = [export_motion(cfg, load_motion(trial), out / "articulate_box.glb", "articulate_box.npz")]
        run = box_sequence(work)
        written.append(Path(shutil.copyfile(run / "chain.glb", out / "sequence_box.glb")))
        summary = json.loads((run / "sequence.json").read_text())
        keep = {k: v for k, v in summary.items() if k not in ("pictures", "viewer")}  # paths of a temporary run dir
        written.append(atomic_write_text(out / "sequence_box.json", json.dumps(keep, indent=2) + "\n"))
    return written


# --- the command line ------------------------------------------------------------------------------
USAGE = (
    "usage: python -m src.viz.export motion=<file.npz or folder> [out=<file.glb or folder>] "
    "[Hydra overrides of the generate config, e.g. objects.reference_dir=<dir>]; "
    "python -m src.viz.export examples=<folder> (the docs' examples)"
)


def parse_args(argv: Sequence[str]) -> dict:
    """{motion, out, examples, overrides} of ``key=value`` arguments; bad ones raise ValueError with the usage."""
    args: dict = {"motion": None, "out": None, "examples": None, "overrides": []}
    for arg in argv:
        key, eq, value = arg.partition("=")
        if not eq or not key:
            raise ValueError(f"{arg!r} is not key=value; {USAGE}")
        if key in ("motion", "out", "examples"):
            if not value:
                raise ValueError(f"{key}= needs a path; {USAGE}")
            args[key] = value
        else:
            args["overrides"].append(arg)
    if not args["motion"] and not args["examples"]:
        raise ValueError(f"motion= is missing: pass a motion file (.npz) or a folder of them; {USAGE}")
    if args["motion"] and args["examples"]:
        raise ValueError(f"pass motion= or examples=, not both; {USAGE}")
    return args


def run(argv: Sequence[str]) -> list[Path]:
    """The command line's work: errors raise (``main`` turns them into one line)."""
    from src.cli import compose

    args = parse_args(argv)
    if args["examples"]:
        return write_examples(args["examples"])
    motion, out = args["motion"], args["out"]
    if not Path(motion).expanduser().exists():
        raise FileNotFoundError(
            f"motion={motion}: no such file or folder; pass a motion file (.npz) written by "
            "src.generate or by src.evaluate eval.save_motions=true, or a folder of them"
        )
    try:
        files = motion_files(Path(motion).expanduser())
    except FileNotFoundError:
        raise FileNotFoundError(f"motion={motion}: no .npz motion files in this folder") from None
    if out and out.endswith(".glb") and len(files) > 1:
        raise ValueError(f"out={out}: {len(files)} motion files need a folder, not one .glb")
    cfg = compose("generate", args["overrides"])
    if out and out.endswith(".glb"):
        return [export_motion(cfg, load_motion(files[0]), out, files[0].name)]
    return export_motion_files(cfg, files, out)


def main(argv: Sequence[str] | None = None) -> list[Path]:
    from src.cli import full_error, report

    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__.split("\n\n")[0] + "\n\n" + USAGE)
        return []
    try:
        written = run(argv)
    except Exception as exc:  # one line for the user, as the Hydra entry points do (src.cli)
        if full_error():
            raise
        report(exc)
        raise SystemExit(1) from None
    for path in written:
        print(f"[export] {path} ({path.stat().st_size // 1024} KB)")
    return written


if __name__ == "__main__":
    main()
