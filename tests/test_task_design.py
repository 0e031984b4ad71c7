"""One task design: per-env parts and goals, the grasp task, motion synthesis (CPU backend)."""

from __future__ import annotations

import copy

import gymnasium as gym
import pytest
import torch

import src.envs  # noqa: F401
from src.assets.hand import open_hand_geometry
from src.envs.references import default_reference_dir, reference_file
from src.envs.state import PART_BASE, PART_TOP, SimReadout
from src.envs.step_math import STAGE_GRASP, STAGE_SYNTHESIS, StepMath
from src.mdp.control import carried_wrist_pose, minimum_jerk, synthesis_profile_pose, synthesis_wrist_targets
from src.mdp.kinematics import HandKinematics
from src.mdp.rotations import euler_xyz_to_matrix, geodesic_angle, mat_mul, mat_vec, rotvec_to_matrix
from src.mdp.terms import RewardTerms
from src.references.schema import load_references, save_references


def grasp_reference_dir(tmp_path, obj="box"):
    """A reference root whose references are the shipped articulation poses relabelled as base grasps:
    enough to exercise the grasp task's plumbing (frames, contacts, stages) without relying on a hold."""
    refs = load_references(reference_file(default_reference_dir(), "train", obj))
    grasps = []
    for ref in refs:
        g = copy.deepcopy(ref)
        g.kind, g.part, g.name = "grasp", "bottom", ref.name.replace("articulate", "grasp")
        grasps.append(g)
    save_references(tmp_path / "train" / f"{obj}.json", refs + grasps)
    return tmp_path


def make(task="Grasp", **kw):
    kw.setdefault("hands", ("right",))
    kw.setdefault("objects", ("box",))
    return gym.make(f"ArtiGrasp-{task}-v1", num_envs=1, sim_backend="physx_cpu", **kw).unwrapped


@pytest.mark.parametrize("hands", [("right",), ("left",), ("right", "left")])
def test_grasp_env_resets_and_steps_with_one_and_two_hands(tmp_path, hands):
    env = make(hands=hands, reference_dir=str(grasp_reference_dir(tmp_path)), fix_base=False)
    obs, info = env.reset(seed=0)
    assert all(env.bank.references[i].kind == "grasp" for i in range(len(env.bank.references)))
    for _ in range(3):
        obs, reward, _, _, info = env.step({s: torch.zeros(1, 51) for s in hands})
    assert set(obs["extra"]) == {*hands, "targets"} and obs["extra"][hands[0]].shape == (1, 276)
    assert torch.isfinite(reward).all() and info["stage"].item() == STAGE_GRASP
    assert float(info["target_angle"]) == 0.0  # a grasp keeps the part closed
    # Grasp references act on the base: every hand's goals live in the base frame.
    assert all(int(env.episode.goals[s]["part"][0]) == PART_BASE for s in hands)
    env.close()


def test_articulation_references_act_on_the_top_and_count_only_its_contacts():
    env = make("Articulate")
    env.reset(seed=0)
    goals = env.episode.goals["right"]
    assert int(goals["part"][0]) == PART_TOP and goals["contact_parts"][0].tolist() == [1.0, 0.0]
    env.close()


def synthetic_readout(n, sides, angle):
    gen = torch.Generator().manual_seed(1)
    q = {s: 0.2 * torch.randn(n, 51, generator=gen) for s in sides}
    qd = {s: torch.randn(n, 51, generator=gen) for s in sides}
    quat = torch.nn.functional.normalize(torch.randn(n, 4, generator=gen), dim=-1)
    return SimReadout(
        torch.randn(n, 3, generator=gen),
        quat,
        torch.randn(n, 3, generator=gen),
        torch.randn(n, 3, generator=gen),
        torch.full((n,), angle),
        torch.randn(n, generator=gen),
        q,
        qd,
        torch.rand(n, 16 * len(sides), 2, 3, generator=gen),
    )


def synthetic_episode(n, sides, part, contact_parts):
    gen = torch.Generator().manual_seed(2)
    goals = {
        s: dict(
            finger_q=torch.randn(n, 45, generator=gen),
            wrist_pos_p=torch.randn(n, 3, generator=gen),
            wrist_rot_p=rotvec_to_matrix(torch.randn(n, 3, generator=gen)),
            keypoints_p=torch.randn(n, 21, 3, generator=gen),
            contacts=(torch.rand(n, 16, generator=gen) > 0.5).float(),
            active=torch.ones(n, dtype=torch.bool),
            part=part.clone(),
            contact_parts=contact_parts.clone(),
        )
        for s in sides
    }
    eye = torch.eye(3).repeat(n, 1, 1)
    return dict(
        goals=goals,
        root_pos={s: torch.zeros(n, 3) for s in sides},
        root_rot={s: eye.clone() for s in sides},
        target_angle=torch.full((n,), 0.7),
        init_angle=torch.zeros(n),
        base_pos_init=torch.zeros(n, 3),
        base_rot_init=eye.clone(),
        base_quat_init=torch.tensor([1.0, 0.0, 0.0, 0.0]).repeat(n, 1),
        base_pos_goal=torch.zeros(n, 3),
        target_base_pos=torch.zeros(n, 3),
        target_base_rot=eye.clone(),
        target_base_quat=torch.tensor([1.0, 0.0, 0.0, 0.0]).repeat(n, 1),
        stage=torch.zeros(n, dtype=torch.long),
        stage_steps=torch.zeros(n, dtype=torch.long),
        mass_top=torch.full((n,), 0.13),
        mass_bottom=torch.full((n,), 0.96),
        hold_q={s: torch.zeros(n, 51) for s in sides},
        max_opening=torch.zeros(n),
        max_lift=torch.zeros(n),
    )


def rows(tree, i):
    if isinstance(tree, dict):
        return {k: rows(v, i) for k, v in tree.items()}
    return tree[i : i + 1] if isinstance(tree, torch.Tensor) and tree.dim() > 0 else tree


def test_a_mixed_batch_gives_each_env_the_features_and_contacts_of_its_own_part():
    """Env 0 opens the top, env 1 grasps the whole object: the batched pass equals each env alone,
    and the two differ (frames at a non-zero angle, contacts of one part vs both)."""
    sides = ("right",)
    kin = {"right": HandKinematics(open_hand_geometry("right"))}
    weights = {"keypoint_position": 3.0, "pose_error": 0.2, "contact_fraction": 1.5, "contact_impulse": 1.5}
    math = StepMath(
        sides,
        kin,
        RewardTerms(weights),
        fix_base=False,
        articulation_features=True,
        impulse_cap_per_kg=5.0,
        keypoint_scale=torch.ones(21),
    )
    one = rows(synthetic_readout(1, sides, angle=0.8).__dict__, 0)
    readout = SimReadout(
        **{
            k: torch.cat([v, v]) if isinstance(v, torch.Tensor) else {s: torch.cat([x, x]) for s, x in v.items()}
            for k, v in one.items()
        }
    )  # two identical envs
    part = torch.tensor([PART_TOP, PART_BASE])
    contact_parts = torch.tensor([[1.0, 0.0], [1.0, 1.0]])
    episode = synthetic_episode(2, sides, part, contact_parts)
    for key in ("finger_q", "wrist_pos_p", "wrist_rot_p", "keypoints_p", "contacts"):
        episode["goals"]["right"][key][1] = episode["goals"]["right"][key][0]  # same goals: only the part differs
    mixed = math(readout, episode)
    for i in range(2):
        alone = math(SimReadout(**rows(readout.__dict__, i)), rows(episode, i))
        torch.testing.assert_close(mixed["obs"]["right"][i : i + 1], alone["obs"]["right"])
        torch.testing.assert_close(mixed["hand_reward"]["right"][i : i + 1], alone["hand_reward"]["right"])
    obs = mixed["obs"]["right"]
    assert not torch.allclose(obs[0], obs[1])
    impulses = readout.impulses[0, :16]  # (16, 2, 3)
    torch.testing.assert_close(obs[0, 90:106], impulses[:, 0].norm(dim=-1))  # the top's contacts only
    torch.testing.assert_close(obs[1, 90:106], impulses.sum(1).norm(dim=-1))  # the whole object's


def test_a_goal_changed_mid_episode_changes_the_features():
    env = make("Articulate")
    env.reset(seed=0, options={"target_angle": 0.6, "noise": False})
    obs, *_ = env.step({"right": torch.zeros(1, 51)})
    before = obs["extra"]["right"].clone()
    env.set_targets(target_angle=torch.tensor([1.4]))
    after = env._get_obs_extra({})["right"]
    obs, *_ = env.step({"right": torch.zeros(1, 51)})
    env.close()
    assert after[0, -1] - before[0, -1] == pytest.approx(0.8, abs=1e-5)  # g_a = ω̄ − ω, the last feature
    torch.testing.assert_close(after[0, :-1], before[0, :-1])
    assert float(obs["extra"]["right"][0, -1]) > 1.3


def test_synthesis_carries_a_rigidly_held_object_to_its_target():
    """Applied step after step (as if the hand held the object rigidly), the synthesis targets bring
    the object to the target pose, and the hand keeps its pose relative to the object."""
    n = 3
    gen = torch.Generator().manual_seed(0)
    base_pos, base_rot = (
        torch.randn(n, 3, generator=gen) * 0.1,
        rotvec_to_matrix(torch.randn(n, 3, generator=gen) * 0.5),
    )
    target_pos = base_pos + torch.tensor([0.1, -0.05, 0.3])
    target_rot = mat_mul(rotvec_to_matrix(torch.tensor([[0.2, -0.3, 0.1]]).expand(n, 3)), base_rot)
    grip_pos_b = torch.tensor([0.05, -0.08, 0.02]).expand(n, 3)  # the wrist in the object frame
    grip_rot_b = rotvec_to_matrix(torch.tensor([[0.3, 0.1, -1.0]]).expand(n, 3))
    root_pos, root_rot = torch.zeros(n, 3), torch.eye(3).repeat(n, 1, 1)
    q = torch.zeros(n, 51)
    for k in range(1, 400):
        wrist_pos = base_pos + mat_vec(base_rot, grip_pos_b)
        wrist_rot = mat_mul(base_rot, grip_rot_b)
        frac = torch.full((n,), min(1.0, 0.01 * k))
        t = synthesis_wrist_targets(
            wrist_pos, wrist_rot, base_pos, base_rot, target_pos, target_rot, root_pos, root_rot, q, frac, frac
        )
        # The hand reaches its targets; the object moves with it (rigid grasp).
        new_wrist_rot = euler_xyz_to_matrix(t[:, 3:])
        base_rot = mat_mul(new_wrist_rot, grip_rot_b.transpose(-1, -2))
        base_pos = t[:, :3] - mat_vec(base_rot, grip_pos_b)
        q[:, :6] = t
    torch.testing.assert_close(base_pos, target_pos, atol=1e-4, rtol=0)
    assert float(geodesic_angle(base_rot, target_rot).max()) < 1e-3


def test_the_grasp_stage_hands_over_to_synthesis_and_the_wrist_heads_for_the_target(tmp_path):
    # The profile schedule's path takes 0.3 s (30 steps) here: it is done before the 60 synthesis steps end.
    env = make(
        reference_dir=str(grasp_reference_dir(tmp_path)),
        fix_base=False,
        grasp_steps=5,
        episode_length=65,
        synthesis={"duration": 0.3},
    )
    offset = torch.tensor([[0.0, 0.0, 0.3, 0.0, 0.0, 0.0]])
    _, info = env.reset(seed=0, options={"target_base_offset": offset, "noise": False})
    torch.testing.assert_close(info["target_base_pos"], info["base_pos_init"] + offset[:, :3])
    stages, wrist_z = [], []
    for _ in range(40):
        _, _, _, _, info = env.step({"right": torch.zeros(1, 51)})
        stages.append(int(info["stage"]))
        wrist_z.append(float(env.current_state.hands["right"].wrist_pos_w[0, 2]))
    env.close()
    assert stages[:4] == [STAGE_GRASP] * 4 and stages[5:] == [STAGE_SYNTHESIS] * 35
    torch.testing.assert_close(env.episode.base_pos_goal, info["target_base_pos"])  # reward's base goal handed over
    assert wrist_z[-1] > wrist_z[5] + 0.2  # the synthesis lifts the wrist toward the raised target (0.3 m)


def test_the_profile_schedule_starts_and_ends_at_rest_and_carries_the_wrist_to_the_target_offset():
    n = 4
    gen = torch.Generator().manual_seed(1)
    start_pos, start_rot = (
        torch.randn(n, 3, generator=gen) * 0.1,
        rotvec_to_matrix(torch.randn(n, 3, generator=gen) * 0.5),
    )
    target_pos = start_pos + torch.tensor([0.1, -0.05, 0.3])
    target_rot = mat_mul(rotvec_to_matrix(torch.tensor([[0.2, -0.3, 0.1]]).expand(n, 3)), start_rot)
    wrist_pos = start_pos + torch.tensor([0.05, -0.08, 0.02])
    wrist_rot = rotvec_to_matrix(torch.tensor([[0.3, 0.1, -1.0]]).expand(n, 3))
    t = torch.linspace(0, 1, 101)
    s = minimum_jerk(t)
    assert float(s[0]) == 0.0 and float(s[-1]) == pytest.approx(1.0)
    speed = s.diff()
    assert float(speed[0]) < 1e-4 and float(speed[-1]) < 1e-4 and bool((speed >= 0).all())  # at rest at both ends
    for progress, (want_pos, want_rot) in (
        (0.0, (start_pos, start_rot)),
        (1.0, (target_pos, target_rot)),
        (1.5, (target_pos, target_rot)),
    ):  # and it stays there
        pos, rot = synthesis_profile_pose(start_pos, start_rot, target_pos, target_rot, torch.full((n,), progress))
        torch.testing.assert_close(pos, want_pos, atol=1e-5, rtol=0)
        assert float(geodesic_angle(rot, want_rot).max()) < 1e-3  # float32 acos near 1
        carried_pos, carried_rot = carried_wrist_pose(pos, rot, start_pos, start_rot, wrist_pos, wrist_rot)
        # the wrist keeps its pose in the base frame
        torch.testing.assert_close(
            mat_vec(rot.transpose(-1, -2), carried_pos - pos),
            mat_vec(start_rot.transpose(-1, -2), wrist_pos - start_pos),
            atol=1e-5,
            rtol=0,
        )
        torch.testing.assert_close(
            mat_mul(rot.transpose(-1, -2), carried_rot),
            mat_mul(start_rot.transpose(-1, -2), wrist_rot),
            atol=1e-5,
            rtol=0,
        )


def test_the_composed_dynamic_sequence_visits_its_stages_in_order_and_hands_goals_over(tmp_path):
    from src.envs.dynamic import ARTICULATE, GRASP, LIFT, RELEASE, RELOCATE, SEQUENCE, TRANSIT

    sequence = {
        "compose": True,
        "grasp_steps": 4,
        "lift_steps": 3,  # merged into the dynamic task's sequence
        "relocate_steps": 3,
        "release_steps": 3,
        "transit_steps": 4,
        "articulate_steps": 5,
    }
    env = make("Dynamic", reference_dir=str(grasp_reference_dir(tmp_path)), fix_base=False, sequence=sequence)
    grasps, arts = env.bank.indices("grasp"), env.bank.indices("articulate")
    offset = torch.tensor([[-0.08, -0.06, 0.0, 0.0, 0.0, 0.3]])
    _, info = env.reset(
        seed=0,
        options={
            "reference_index": grasps[0],
            "articulation_reference_index": arts[0],
            "target_angle": 0.55,
            "target_base_offset": offset,
            "noise": False,
        },
    )
    ep = env.episode
    assert int(ep.reference_index[0]) == grasps[0] and float(info["target_angle"]) == 0.0
    final_target = info["target_base_pos"].clone()
    seen, goals_at = [], {}
    for _ in range(env.sequence_length):
        _, _, _, _, info = env.step({"right": torch.zeros(1, 51)})
        stage = int(info["stage"])
        if not seen or seen[-1] != stage:
            seen.append(stage)
            goals_at[stage] = (
                int(ep.reference_index[0]),
                ep.target_base_pos[0].clone(),
                float(ep.target_angle[0]),
                int(ep.control[0]),
            )
    env.close()
    assert seen == [GRASP, LIFT, RELOCATE, RELEASE, TRANSIT, ARTICULATE] and len(SEQUENCE) == 6
    # lift: the base target is its start raised by lift_height; relocate: the episode's target.
    assert goals_at[LIFT][1][2] == pytest.approx(
        float(final_target[0, 2]) + env.cfg.task.sequence.lift_height, abs=1e-5
    )
    torch.testing.assert_close(goals_at[RELOCATE][1], final_target[0])
    # transit hands the goals over to the articulation reference and its target angle.
    assert goals_at[RELEASE][0] == grasps[0] and goals_at[TRANSIT][0] == arts[0]
    assert goals_at[TRANSIT][2] == pytest.approx(0.55) and goals_at[RELOCATE][2] == 0.0
    assert [goals_at[s][3] for s in seen] == [0, 1, 1, 2, 2, 0]  # policy, synthesis, script, policy
