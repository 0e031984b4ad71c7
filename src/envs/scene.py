"""Scene pieces shared by the grasp, articulate and dynamic tasks: table, objects, contacts."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import sapien
import torch
from mani_skill.utils.structs.articulation import Articulation

from src.assets.registry import ObjectAsset
from src.envs.agents import SELF_COLLISION_BIT, TABLE_IGNORE_BITS

TABLE_HALF_SIZE = (0.6, 0.6, 0.05)  # top surface at z = 0


def build_table(scene) -> object:
    """A static box whose top is the plane z = 0. Hands pass through it: it carries every hand's bit."""
    builder = scene.create_actor_builder()
    builder.add_box_collision(half_size=TABLE_HALF_SIZE)
    if scene.can_render():  # creating a render material needs a rendering device
        builder.add_box_visual(
            half_size=TABLE_HALF_SIZE, material=sapien.render.RenderMaterial(base_color=[0.6, 0.5, 0.4, 1])
        )
    builder.initial_pose = sapien.Pose(p=[0, 0, -TABLE_HALF_SIZE[2]])
    table = builder.build_static(name="table")
    for obj in table._objs:
        for shape in obj.find_component_by_type(sapien.physx.PhysxRigidStaticComponent).get_collision_shapes():
            groups = shape.get_collision_groups()
            groups[2] |= TABLE_IGNORE_BITS
            shape.set_collision_groups(groups)
    return table


def filter_hand_collisions(articulation: Articulation, side: str) -> None:
    """No self-contacts inside one hand and (with the table's bits) no hand–table contacts; hand–hand
    and hand–object contacts stay on, because each hand carries only its own bit."""
    for link in articulation.get_links():
        for obj in link._objs:
            for shape in obj.get_collision_shapes():
                groups = shape.get_collision_groups()
                groups[2] |= SELF_COLLISION_BIT[side]
                shape.set_collision_groups(groups)


def rest_pose(asset: ObjectAsset, xy: Sequence[float] = (0.0, 0.0)) -> sapien.Pose:
    return sapien.Pose(p=[float(xy[0]), float(xy[1]), asset.rest_z], q=list(asset.rest_quat_wxyz))


def parse_object(scene, asset: ObjectAsset, fix_base: bool):
    """The ManiSkill articulation builder of one object's URDF (bound to ``scene``)."""
    loader = scene.create_urdf_loader()
    loader.fix_root_link = fix_base
    return loader.parse(str(asset.urdf_path))["articulation_builders"][0]


def load_objects(scene, assets: Sequence[ObjectAsset], fix_base: bool) -> Articulation:
    """One articulated object per sub-scene (assets[i] in env i), merged into one batched view.

    Each distinct URDF is parsed once (1.2 ms each on a CPU core here: 5 s at 4096 envs) and its
    builder builds the object in every sub-scene that holds it; ManiSkill's builder keeps nothing
    of a build but its name, pose and scene indices, all set anew before each one. The objects are
    built one sub-scene at a time, in env order, because the merged view's rows follow the order of
    the articulations it merges: one build per asset over all its sub-scenes would put the rows of
    mixed objects out of env order.
    """
    num_envs = scene.num_envs
    if len(assets) != num_envs:
        raise ValueError(f"load_objects needs one asset per env ({num_envs}), got {len(assets)}")
    builders = {}
    arts = []
    for i, asset in enumerate(assets):
        key = str(asset.urdf_path)
        if key not in builders:
            builders[key] = parse_object(scene, asset, fix_base)
        builder = builders[key]
        builder.initial_pose = rest_pose(asset)
        builder.set_scene_idxs([i])
        arts.append(builder.build(name=f"object-{i}"))
    if num_envs == 1:
        return arts[0]
    # Every object has the same two links (bottom, top), so links can be merged too: the task
    # reads links_map["top"] / ["bottom"] across all sub-scenes.
    merged = Articulation.merge(arts, name="object", merge_links=True)
    # ManiSkill's state dict (get_state_dict, RecordEpisode, reset_to_env_states) would otherwise
    # hold one (1, D) entry per sub-scene, thousands of keys; the merged view is one (N, D) entry.
    for art in arts:
        scene.remove_from_state_dict_registry(art)
    scene.add_to_state_dict_registry(merged)
    return merged


def set_hinge_stop(joint, stop: float) -> None:
    """Lower a revolute joint's upper limit to ``stop`` (rad) in every sub-scene where it is higher
    (``objects.hinge_stop``): a lid stay, as on a real box. Prismatic joints keep their limits."""
    for obj in joint._objs:
        if obj.type not in ("revolute", "revolute_unwrapped"):
            continue
        ((lo, hi),) = obj.limits
        if hi > stop:
            obj.limits = [[lo, max(lo, stop)]]


class CpuContactReader:
    """Per-link contact impulses between hands and object parts from one pass over PhysX contacts.

    ``read()`` -> (1, L, P, 3) summed impulse vectors (N·s over the last substep) on link l of the
    hands from object part p. ``links`` and ``parts`` are ManiSkill links. CPU only: ManiSkill's
    pairwise query loops over all contacts per pair, which would be 32 loops per hand per step.
    """

    def __init__(self, scene, links: Sequence, parts: Sequence):
        self.px = scene.px
        # SAPIEN hands out the same Python object for a body each time, so body pairs key a dict
        # directly: one lookup per contact gives the (link, part) row and the impulse's sign (PhysX
        # reports the impulse on the pair's first body), with no per-contact name lookups.
        self.row_of: dict[tuple, tuple[int, float]] = {}
        for i, link in enumerate(links):
            for j, part in enumerate(parts):
                row = i * len(parts) + j
                self.row_of[(link._bodies[0], part._bodies[0])] = (row, 1.0)
                self.row_of[(part._bodies[0], link._bodies[0])] = (row, -1.0)
        self.shape = (1, len(links), len(parts), 3)

    def read_array(self) -> np.ndarray:
        """The impulses as a flat float32 array (L·P·3,), rows (link, part) in order."""
        # Sums of Python floats into a list: a numpy op on a 3-vector costs a microsecond, a float
        # add ~30 ns. PhysX hands out each point's impulse as a fresh array, read by one ``tolist``.
        sums = [0.0] * (self.shape[1] * self.shape[2] * 3)
        row_of = self.row_of
        for contact in self.px.get_contacts():
            hit = row_of.get(tuple(contact.bodies))
            if hit is None:
                continue
            row, sign = hit
            at = 3 * row
            for point in contact.points:
                x, y, z = point.impulse.tolist()
                sums[at] += sign * x
                sums[at + 1] += sign * y
                sums[at + 2] += sign * z
        return np.array(sums, dtype=np.float32)

    def read(self) -> torch.Tensor:
        return torch.from_numpy(self.read_array().reshape(self.shape))


class GpuContactReader:
    """Same result as :class:`CpuContactReader` for all sub-scenes from one batched PhysX query."""

    def __init__(self, scene, links: Sequence, parts: Sequence):
        self.px = scene.px
        self.num_envs = scene.num_envs
        pairs = []
        for link in links:
            for part in parts:
                pairs += list(zip(link._bodies, part._bodies))
        self.query = self.px.gpu_create_contact_pair_impulse_query(pairs)
        self.shape = (len(links), len(parts), self.num_envs, 3)

    def read(self) -> torch.Tensor:
        self.px.gpu_query_contact_pair_impulses(self.query)
        impulses = self.query.cuda_impulses.torch().clone().reshape(self.shape)
        return impulses.permute(2, 0, 1, 3)


def closed_centre(asset: ObjectAsset) -> list[float]:
    """Centre of the closed object's bounding box in the canonical frame (the pre-grasp offset points away from it)."""
    lo, hi = np.asarray(asset.meta["extent_closed"], dtype=np.float64).reshape(2, 3)
    return ((lo + hi) / 2).tolist()
