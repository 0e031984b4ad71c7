"""MANO-topology hands as ManiSkill agents.

Each hand is a fixed-root articulation (3 prismatic + 3 revolute wrist joints, 45 finger joints)
driven by an absolute, un-normalised PD joint-position controller. The task turns the policy's
residual actions into those absolute targets (``src.mdp.control``); the controller only owns the
drives. Agent classes are made per (side, URDF, gains), so Hydra can change gains and the hand
model without editing code; the two default open hands are also registered by uid for use outside
Hydra (``gym.make(..., robot_uids=("artigrasp_open_hand_right",))``).
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import astuple, dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from mani_skill.agents.base_agent import BaseAgent
from mani_skill.agents.controllers import PDJointPosControllerConfig
from mani_skill.agents.registration import register_agent

from src.assets.hand import NUM_DOF, check_side, joint_names

REPO_ROOT = Path(__file__).resolve().parents[2]
OPEN_HAND_URDF = {side: REPO_ROOT / "assets" / "hands" / f"open_{side}.urdf" for side in ("right", "left")}

# Bits in PhysX collision group 2. SAPIEN (CPU and GPU) drops a shape pair when their group-2 words
# share a bit and the low 16 bits of their group-3 words are equal (0 on every shape here). Each
# hand carries only its own bit: its phalanges overlap at the joints, so it ignores itself, but the
# two hands share no bit and touch each other. The table carries every hand's bit, so the hands
# pass through it as in the official code while the object still rests on it. ManiSkill uses bit
# 29 for its own "disable self collisions", so these stay below it.
SELF_COLLISION_BIT = {"right": 1 << 24, "left": 1 << 23}
TABLE_IGNORE_BITS = SELF_COLLISION_BIT["right"] | SELF_COLLISION_BIT["left"]


@dataclass(frozen=True)
class HandGains:
    """PD gains per joint group (stiffness in N/m or N·m/rad, damping in N·s/m or N·m·s/rad).

    The values are the config's ``hand.gains`` (src.config.schema.PDGains); :func:`shipped_gains` the defaults.
    """

    wrist_translation_p: float
    wrist_translation_d: float
    wrist_rotation_p: float
    wrist_rotation_d: float
    finger_p: float
    finger_d: float
    force_limit: float

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        stiffness = np.array([self.wrist_translation_p] * 3 + [self.wrist_rotation_p] * 3 + [self.finger_p] * 45)
        damping = np.array([self.wrist_translation_d] * 3 + [self.wrist_rotation_d] * 3 + [self.finger_d] * 45)
        return stiffness, damping


def shipped_gains() -> HandGains:
    """The default gains (``hand.gains`` of the config schema), for agents made without a config."""
    from src.config.schema import PDGains

    return HandGains(**dataclasses.asdict(PDGains()))


class HandAgent(BaseAgent):
    """Base class of the hand agents; ``side`` and ``gains`` are set on the concrete subclass."""

    side: str = "right"
    gains: HandGains | None = None  # None: shipped_gains()
    fix_root_link = True
    # Self-collision filtering is done per hand in the task (see SELF_COLLISION_BIT).
    disable_self_collisions = False
    load_multiple_collisions = False

    @property
    def _controller_configs(self):
        stiffness, damping = (self.gains or shipped_gains()).arrays()
        pd = PDJointPosControllerConfig(
            joint_names(self.side),
            lower=None,
            upper=None,
            stiffness=stiffness.tolist(),
            damping=damping.tolist(),
            force_limit=(self.gains or shipped_gains()).force_limit,
            normalize_action=False,
            use_delta=False,
        )
        return dict(pd_joint_pos=pd)

    def _after_init(self):
        names = [j.name for j in self.robot.get_active_joints()]
        if sorted(names) != sorted(joint_names(self.side)):
            raise RuntimeError(
                f"hand URDF {self.urdf_path} does not have the expected joints; expected the {NUM_DOF} joints of "
                f"src.assets.hand.joint_names({self.side!r}). Regenerate it with `python -m src.assets.hand`."
            )
        assert len(names) == NUM_DOF


def agent_digest(urdf_path: str, gains: HandGains | None) -> str:
    """8 hex digits naming a (URDF, gains) pair, the same in every process (``hash()`` is salted per process).

    ``gains=None`` means the shipped gains, so it names the same agent as passing them explicitly.
    """
    key = repr((str(urdf_path), astuple(gains or shipped_gains()))).encode()
    return hashlib.sha256(key).hexdigest()[:8]


@lru_cache(maxsize=None)
def make_hand_agent(side: str, urdf_path: str, gains: HandGains | None = None) -> type[HandAgent]:
    """A HandAgent subclass for one side, URDF and gain set (cached: same arguments, same class)."""
    side = check_side(side)
    if not Path(urdf_path).is_file():
        raise FileNotFoundError(
            f"hand URDF {urdf_path} does not exist; for the open hand run `python -m src.assets.hand`, "
            "for the MANO hand run `python -m src.prepare hand=mano mano.root=<dir with MANO_*.pkl>`"
        )
    name = f"artigrasp_hand_{side}_{agent_digest(urdf_path, gains)}"
    return type(name, (HandAgent,), dict(uid=name, side=side, urdf_path=str(urdf_path), gains=gains))


@register_agent()
class OpenHandRight(HandAgent):
    uid = "artigrasp_open_hand_right"
    side = "right"
    urdf_path = str(OPEN_HAND_URDF["right"])


@register_agent()
class OpenHandLeft(HandAgent):
    uid = "artigrasp_open_hand_left"
    side = "left"
    urdf_path = str(OPEN_HAND_URDF["left"])
