"""Collision filtering on the CPU backend: hands touch each other and the object, never the table or themselves.

SAPIEN drops a shape pair when their collision-group-2 words share a bit and the low 16 bits of
their group-3 words are equal; these tests check the filter through what PhysX actually reports.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import sapien

import src.envs  # noqa: F401
from src.envs.agents import SELF_COLLISION_BIT, TABLE_IGNORE_BITS


@pytest.fixture(scope="module")
def two_hands():
    env = gym.make(
        "ArtiGrasp-Articulate-v1", hands=("right", "left"), objects=("box",), num_envs=1, sim_backend="physx_cpu"
    ).unwrapped
    env.reset(seed=0)
    yield env
    env.close()


def owner_of(env) -> dict:
    """PhysX body -> 'right' | 'left' | 'table' | 'object'."""
    owner = {}
    for side, agent in env.hand_agents.items():
        for link in agent.robot.get_links():
            owner.update({b: side for b in link._bodies})
    for link in env.obj.get_links():
        owner.update({b: "object" for b in link._bodies})
    for body in env.table._bodies:
        owner[body] = "table"
    return owner


def contact_pairs(env) -> set[tuple[str, str]]:
    """Owners of every body pair PhysX reports in contact after one substep (sorted pairs)."""
    env.scene.step()
    owner = owner_of(env)
    pairs = set()
    for contact in env.scene.px.get_contacts():
        if not contact.points:
            continue
        a, b = (owner.get(body, "?") for body in contact.bodies)
        pairs.add(tuple(sorted((a, b))))
    return pairs


def place_hands(env, right_xyz, left_xyz) -> None:
    """Both hands' roots at the given world points (identity rotation), fingers flat, at rest."""
    for side, xyz in (("right", right_xyz), ("left", left_xyz)):
        robot = env.hand_agents[side].robot
        robot.set_root_pose(sapien.Pose(p=list(xyz)))
        robot.set_qpos(np.zeros(51))
        robot.set_qvel(np.zeros(51))
        for joint in robot._objs[0].get_active_joints():
            joint.set_drive_target(0.0)


def test_the_two_hands_collide_with_each_other(two_hands):
    env = two_hands
    # Far from the object (at the origin), both hands in the same place, above the table.
    place_hands(env, (0.4, 0.4, 0.3), (0.4, 0.41, 0.3))
    pairs = contact_pairs(env)
    assert ("left", "right") in pairs, f"no right-hand/left-hand contact; PhysX reported {sorted(pairs)}"


def test_hands_pass_through_the_table_and_ignore_themselves(two_hands):
    env = two_hands
    # Each hand alone, sunk into the table top (z = 0), far from the other hand and the object.
    place_hands(env, (0.4, 0.4, 0.0), (-0.4, -0.4, 0.0))
    pairs = contact_pairs(env)
    assert not {("right", "table"), ("left", "table")} & pairs, f"a hand touched the table: {sorted(pairs)}"
    assert ("right", "right") not in pairs and ("left", "left") not in pairs, f"self-contact: {sorted(pairs)}"


def test_collision_bits_are_distinct_per_hand_and_all_on_the_table():
    assert SELF_COLLISION_BIT["right"] & SELF_COLLISION_BIT["left"] == 0
    assert TABLE_IGNORE_BITS == SELF_COLLISION_BIT["right"] | SELF_COLLISION_BIT["left"]
