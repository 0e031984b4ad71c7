"""World-frame triangle meshes of what a scene holds: hand links, object parts, the table.

Drawn without a renderer (``src.viz.keyframes``): each PhysX collision shape becomes triangles
in the world frame, capsules and boxes of the hand links and the convex hulls (CoACD) of the
object parts, from the poses the simulator holds now. Reading shapes from the scene rather than
the URDF keeps the pictures true to what is simulated, for any hand (open or MANO) or object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien
from scipy.spatial.transform import Rotation

#: mesh kinds, used for colour: hand links, the object's moving part and base, the table top
KINDS = ("hand", "top", "bottom", "table")


@dataclass
class Mesh:
    """Triangles (F, 3, 3) in the world frame (m), and what they belong to (a :data:`KINDS` entry)."""

    triangles: np.ndarray
    kind: str


def pose_matrix(pose: sapien.Pose) -> np.ndarray:
    """(4, 4) homogeneous matrix of a SAPIEN pose (quaternion wxyz)."""
    m = np.eye(4)
    w, x, y, z = pose.q
    m[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
    m[:3, 3] = pose.p
    return m


def box_triangles(half: np.ndarray) -> np.ndarray:
    """12 triangles (12, 3, 3) of an axis-aligned box of half sizes ``half`` (3,) about the origin."""
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return np.array([corners[[a, b, c]] for a, b, c, d in quads] + [corners[[a, c, d]] for a, b, c, d in quads])


def capsule_triangles(radius: float, half_length: float, segments: int = 8, rings: int = 3) -> np.ndarray:
    """Triangles of a capsule along x (PhysX's axis): a cylinder of half length ``half_length``
    capped by hemispheres; (F, 3, 3)."""
    # Profile from one pole to the other: (x, r) pairs, hemisphere, cylinder, hemisphere.
    angles = np.linspace(0, np.pi / 2, rings + 1)
    cap = [(-half_length - radius * np.cos(a), radius * np.sin(a)) for a in angles]
    profile = cap + [(-x, r) for x, r in reversed(cap)]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    rings_xyz = [np.stack([np.full_like(phi, x), r * np.cos(phi), r * np.sin(phi)], axis=1) for x, r in profile]
    tris = []
    for a, b in zip(rings_xyz[:-1], rings_xyz[1:]):
        for i in range(segments):
            j = (i + 1) % segments
            tris += [(a[i], b[i], b[j]), (a[i], b[j], a[j])]
    return np.array(tris)


def shape_triangles(shape) -> np.ndarray | None:
    """Triangles of one PhysX collision shape in its body's frame; None for a kind not drawn."""
    physx = sapien.physx
    if isinstance(shape, physx.PhysxCollisionShapeCapsule):
        tris = capsule_triangles(shape.get_radius(), shape.get_half_length())
    elif isinstance(shape, physx.PhysxCollisionShapeBox):
        tris = box_triangles(np.asarray(shape.get_half_size()))
    elif isinstance(shape, physx.PhysxCollisionShapeConvexMesh):
        vertices = np.asarray(shape.get_vertices()) * np.asarray(shape.get_scale())
        tris = vertices[np.asarray(shape.get_triangles())]
    else:
        return None
    m = pose_matrix(shape.get_local_pose())
    return tris @ m[:3, :3].T + m[:3, 3]


def body_meshes(component, kind: str) -> list[Mesh]:
    """The collision shapes of one rigid body (a link or an actor's component), world frame."""
    m = pose_matrix(component.get_pose())
    out = []
    for shape in component.get_collision_shapes():
        tris = shape_triangles(shape)
        if tris is not None:
            out.append(Mesh(tris @ m[:3, :3].T + m[:3, 3], kind))
    return out


def scene_meshes(env, table: bool = True) -> list[Mesh]:
    """Every hand link, the object's two parts and (``table``) the table top of sub-scene 0 of a
    hand-object env, as world-frame meshes."""
    meshes = []
    for side in env.sides:
        for link in env.hand_agents[side].robot.links:
            meshes += body_meshes(link._objs[0], "hand")
    for link in env.obj.links:
        meshes += body_meshes(link._objs[0], "top" if link.name == "top" else "bottom")
    if table:
        component = env.table._objs[0].find_component_by_type(sapien.physx.PhysxRigidStaticComponent)
        meshes += body_meshes(component, "table")
    return meshes
