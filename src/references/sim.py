"""A minimal plain-SAPIEN CPU scene to make and check references: table, one object, hands.

It mirrors the task environment's physics (``src.envs``) without ManiSkill: 400 Hz physics and
100 Hz control, 20 solver position iterations, one friction coefficient for every contact, hand
links without gravity (ManiSkill's way of balancing the passive forces of a PD-driven robot),
fixed hand roots with the six wrist joints driven in the root frame, the hands passing through
the table and never colliding with themselves, hand PD gains of the config's defaults (``hand.gains``).

Everything is in the canonical joint order of ``src.assets.hand.joint_names``; conversions to
SAPIEN's order happen here. One :class:`HandObjectSim` is built per object and reused for every
trial of that object (loading the hand URDF takes most of a second), so a trial's result depends
only on the object's own trial sequence, never on other objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien
from sapien import physx

from src.assets.hand import contact_link_names, open_hand_geometry, sapien_to_canonical_index
from src.assets.registry import REPO_ROOT, ObjectAsset

HAND_URDF = {side: REPO_ROOT / "assets" / "hands" / f"open_{side}.urdf" for side in ("right", "left")}
TABLE_HALF_SIZE = (0.6, 0.6, 0.05)  # top at z = 0, as in the environment
# Collision group 2 bits: shapes sharing one never collide (the environment's scheme).
SELF_BIT = {"right": 1 << 24, "left": 1 << 23}
TABLE_BIT = 1 << 22
# A contact point this close (m) counts as touching; PhysX also reports points up to the contact
# offset (2 cm) away, which are not touches. Points that push (non-zero impulse) always count.
TOUCH_DISTANCE = 0.0002


@dataclass(frozen=True)
class SimSettings:
    sim_freq: int = 400
    control_freq: int = 100
    friction: float = 1.0
    solver_position_iterations: int = 20
    gains: dict | None = None  # PD gains (hand.gains keys); None: the config's defaults

    @property
    def substeps(self) -> int:
        return self.sim_freq // self.control_freq


def hand_gains(settings: SimSettings) -> dict:
    """The PD gains of ``settings``, else the config's defaults (src.config.schema.PDGains)."""
    from dataclasses import asdict

    from src.config.schema import PDGains

    return dict(settings.gains) if settings.gains is not None else asdict(PDGains())


def _configure_physx(settings: SimSettings) -> None:
    # Global PhysX settings are read when a scene is created; set them every time so a test that
    # changes friction does not leak into the next scene.
    physx.set_shape_config(contact_offset=0.02, rest_offset=0.0)
    physx.set_body_config(
        solver_position_iterations=settings.solver_position_iterations,
        solver_velocity_iterations=1,
        sleep_threshold=0.005,
    )
    physx.set_scene_config(
        gravity=np.array([0.0, 0.0, -9.81]),
        bounce_threshold=2.0,
        enable_pcm=True,
        enable_tgs=True,
        enable_ccd=False,
        enable_enhanced_determinism=False,
        enable_friction_every_iteration=True,
        cpu_workers=0,
    )
    physx.set_default_material(static_friction=settings.friction, dynamic_friction=settings.friction, restitution=0.0)


def _add_group_bits(shapes, bits: int) -> None:
    for shape in shapes:
        groups = shape.get_collision_groups()
        groups[2] |= bits
        shape.set_collision_groups(groups)


class _Hand:
    """One fixed-root hand: joints in canonical order and its 16 contact links."""

    def __init__(self, scene: sapien.Scene, side: str, gains: dict):
        loader = scene.create_urdf_loader()
        loader.fix_root_link = True
        builder = loader.parse(str(HAND_URDF[side]))[0][0]
        for link_builder in builder.link_builders:
            link_builder.visual_records = []  # visuals need a renderer; this scene has none
        self.side = side
        self.art = builder.build()
        self.art.set_name(f"hand_{side}")
        active = self.art.get_active_joints()
        self.to_canonical = sapien_to_canonical_index(side)
        self.joints = [active[i] for i in self.to_canonical]
        p = [gains["wrist_translation_p"]] * 3 + [gains["wrist_rotation_p"]] * 3 + [gains["finger_p"]] * 45
        d = [gains["wrist_translation_d"]] * 3 + [gains["wrist_rotation_d"]] * 3 + [gains["finger_d"]] * 45
        for joint, kp, kd in zip(self.joints, p, d):
            joint.set_drive_properties(float(kp), float(kd), force_limit=float(gains["force_limit"]), mode="force")
            joint.set_friction(0.0)
        links = {link.name: link for link in self.art.get_links()}
        for link in links.values():
            link.disable_gravity = True
            _add_group_bits(link.get_collision_shapes(), SELF_BIT[side] | TABLE_BIT)
        self.contact_links = [links[n] for n in contact_link_names(side)]

    def qpos(self) -> np.ndarray:
        """(51,) joint positions, canonical order."""
        return np.asarray(self.art.get_qpos(), dtype=np.float64)[self.to_canonical]

    def recorded_fingers(self) -> np.ndarray:
        """(45,) finger angles for a reference: the joints now, inside the hand's limits (PhysX lets
        a loaded joint rest a fraction of a milliradian past its limit)."""
        geometry = open_hand_geometry(self.side)
        return np.clip(self.qpos()[6:], geometry.joint_lower[6:], geometry.joint_upper[6:])

    def set_state(self, root: sapien.Pose, q: np.ndarray) -> None:
        self.art.set_root_pose(root)
        sapien_q = np.empty(51, dtype=np.float32)
        sapien_q[self.to_canonical] = q
        self.art.set_qpos(sapien_q)
        self.art.set_qvel(np.zeros(51, dtype=np.float32))
        self.set_targets(q)

    def set_targets(self, q: np.ndarray) -> None:
        for joint, target in zip(self.joints, np.asarray(q, dtype=np.float64).tolist()):
            joint.set_drive_target(target)

    def palm_pose(self) -> sapien.Pose:
        return self.contact_links[0].entity_pose


class HandObjectSim:
    """Table, one articulated object (free or fixed base) and hands for ``sides``."""

    def __init__(
        self, asset: ObjectAsset, sides=("right",), fix_base: bool = False, settings: SimSettings = SimSettings()
    ):
        _configure_physx(settings)
        self.settings, self.asset = settings, asset
        self.scene = sapien.Scene([physx.PhysxCpuSystem()])  # no renderer: runs on any machine
        self.scene.set_timestep(1.0 / settings.sim_freq)
        table = self.scene.create_actor_builder()
        table.add_box_collision(half_size=TABLE_HALF_SIZE)
        table.initial_pose = sapien.Pose(p=[0.0, 0.0, -TABLE_HALF_SIZE[2]])
        table_actor = table.build_static(name="table")
        _add_group_bits(
            table_actor.find_component_by_type(physx.PhysxRigidStaticComponent).get_collision_shapes(), TABLE_BIT
        )
        loader = self.scene.create_urdf_loader()
        loader.fix_root_link = fix_base
        builder = loader.parse(str(asset.urdf_path))[0][0]
        for link_builder in builder.link_builders:
            link_builder.visual_records = []  # visuals need a renderer
        builder.initial_pose = self.rest_pose
        self.obj = builder.build()
        self.obj.set_name("object")
        self.hinge = self.obj.get_active_joints()[0]
        self.hinge.set_friction(0.0)  # SAPIEN ignores URDF joint friction and would leave PhysX's 0.05
        self.parts = {link.name: link for link in self.obj.get_links()}
        gains = hand_gains(settings)
        self.hands = {side: _Hand(self.scene, side, gains) for side in sides}
        self._link_of = {}
        for side, hand in self.hands.items():
            for i, link in enumerate(hand.contact_links):
                self._link_of[link] = (side, i)
        self._part_of = {link: name for name, link in self.parts.items()}
        self.reset_object()

    @property
    def rest_pose(self) -> sapien.Pose:
        return sapien.Pose(p=[0.0, 0.0, self.asset.rest_z], q=list(self.asset.rest_quat_wxyz))

    # ------------------------------------------------------------------ state
    def reset_object(self, angle: float = 0.0) -> None:
        self.obj.set_root_pose(self.rest_pose)
        self.obj.set_qpos(np.array([angle], dtype=np.float32))
        self.obj.set_qvel(np.zeros(1, dtype=np.float32))
        self.obj.set_root_linear_velocity(np.zeros(3, dtype=np.float32))
        self.obj.set_root_angular_velocity(np.zeros(3, dtype=np.float32))

    def park_hand(self, side: str) -> None:
        """Put a hand out of the way (far above the table, fingers straight)."""
        self.hands[side].set_state(sapien.Pose(p=[0.0, -0.8 if side == "right" else 0.8, 0.8]), np.zeros(51))

    def base_pose(self) -> sapien.Pose:
        return self.parts["bottom"].entity_pose

    def angle(self) -> float:
        return float(self.obj.get_qpos()[0])

    # ------------------------------------------------------------------ stepping and contacts
    def step(self, n_control: int = 1) -> ContactSummary:
        """Advance ``n_control`` control steps; contacts after the last, deepest penetration after any.

        Contacts are read once per control step (what the environment sees), not per substep:
        reading them is most of a trial's time.
        """
        deepest = 0.0
        for _ in range(n_control):
            for _ in range(self.settings.substeps):
                self.scene.step()
            summary = self.contacts()
            deepest = max(deepest, summary.penetration)
        summary.penetration = deepest
        return summary

    def contacts(self) -> ContactSummary:
        touching = {side: np.zeros(16, dtype=bool) for side in self.hands}
        parts_touched = {side: set() for side in self.hands}
        hand_hand = False
        deepest = 0.0
        for contact in self.scene.physx_system.get_contacts():
            b0, b1 = contact.bodies
            h0, h1 = self._link_of.get(b0), self._link_of.get(b1)
            p0, p1 = self._part_of.get(b0), self._part_of.get(b1)
            if h0 is not None and h1 is not None:
                if h0[0] != h1[0]:  # the two hands (a hand's own links never collide)
                    for point in contact.points:
                        deepest = max(deepest, -float(point.separation))
                        hand_hand |= point.separation < TOUCH_DISTANCE
                continue
            hand, part = (h0, p1) if h0 is not None else (h1, p0)
            if hand is None or part is None:
                continue
            for point in contact.points:
                deepest = max(deepest, -float(point.separation))
                if point.separation < TOUCH_DISTANCE or any(point.impulse):
                    touching[hand[0]][hand[1]] = True
                    parts_touched[hand[0]].add(part)
        return ContactSummary(touching, parts_touched, hand_hand, deepest)


@dataclass
class ContactSummary:
    touching: dict  # side -> (16,) bool: contact links touching the object
    parts: dict  # side -> set of part names ("bottom", "top") touched
    hand_hand: bool  # the two hands touch each other
    penetration: float  # deepest hand–object or hand–hand penetration (m, >= 0)
