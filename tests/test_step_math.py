"""The per-step math: one pass serves info, observations and reward; compiled and eager agree."""

from __future__ import annotations

import gymnasium as gym
import pytest
import torch

import src.envs  # noqa: F401
from src.envs.compiled import cpp_compiler
from src.mdp import features as F


def make(**kw):
    kw.setdefault("hands", ("right", "left"))
    return gym.make("ArtiGrasp-Articulate-v1", num_envs=1, sim_backend="physx_cpu", objects=("box",), **kw).unwrapped


def rollout(env, steps=25, seed=3):
    obs, _ = env.reset(seed=seed)
    gen = torch.Generator().manual_seed(seed)
    trace = []
    for _ in range(steps):
        action = {s: torch.randn(1, 51, generator=gen) for s in env.sides}
        obs, reward, _, _, info = env.step(action)
        trace.append((obs["extra"], reward, info["hand_reward"], info["reward_terms"], info["success"]))
    return trace


def test_observation_is_the_features_of_the_current_state():
    """The cached pass and a fresh evaluation of the features on ``current_state`` give the same Φ."""
    env = make(hands=("right",))
    env.reset(seed=0)
    gen = torch.Generator().manual_seed(0)
    for _ in range(10):
        obs, *_ = env.step({"right": torch.randn(1, 51, generator=gen)})
    state = env.current_state
    g = env.episode.goals["right"]
    goal = F.HandGoal(g["finger_q"], g["wrist_rot_p"], g["keypoints_p"], g["contacts"], env.episode.target_angle)
    expected = F.hand_object_features(state.hands["right"], state.obj["right"], goal)
    env.close()
    torch.testing.assert_close(obs["extra"]["right"], expected)


def test_every_reward_term_is_logged_per_hand_and_sums_to_the_hand_reward():
    env = make(hands=("right",))
    trace = rollout(env, steps=5)
    env.close()
    _, reward, hand_reward, terms, _ = trace[-1]
    # Fixed base: every term the task weights but the base displacement.
    weighted = {t for t, w in env.reward_terms.weights.items() if w and t != "base_displacement"}
    assert weighted and set(terms["right"]) == {f"reward/{t}" for t in weighted}
    torch.testing.assert_close(sum(terms["right"].values()), hand_reward["right"])
    torch.testing.assert_close(reward, hand_reward["right"])


TASK_IDS = {"articulate": "ArtiGrasp-Articulate-v1", "grasp": "ArtiGrasp-Grasp-v1", "dynamic": "ArtiGrasp-Dynamic-v1"}


@pytest.mark.slow
@pytest.mark.skipif(cpp_compiler() is None, reason="sim.compile needs a C++ compiler (g++); the env runs eager without")
@pytest.mark.parametrize("task", sorted(TASK_IDS))
@pytest.mark.parametrize("hands", [("right",), ("right", "left")], ids=["one_hand", "two_hands"])
def test_compiled_step_math_matches_eager(task, hands):
    """sim.compile (the default: torch.compile of the step math) changes speed, not results: the same
    random steps give the same observations, rewards, reward terms and success, on every task."""

    def make_task(compiled):
        return gym.make(
            TASK_IDS[task],
            num_envs=1,
            hands=hands,
            objects=("box",),
            fix_base=task == "articulate",
            cfg={"sim": {"compile": compiled, "compile_after_steps": 0}},
        ).unwrapped

    eager, compiled = make_task(False), make_task(True)
    assert compiled._step_fn.compiled, compiled._step_fn.fallback_reason
    a, b = rollout(eager, steps=40), rollout(compiled, steps=40)
    assert compiled._step_fn.compiled, compiled._step_fn.fallback_reason  # no fallback on the way
    for env in (eager, compiled):  # info holds copies: the env rewrites its episode tensors in place
        obs, _, _, _, info = env.step({s: torch.zeros(1, 51) for s in hands})
        before = (info["target_angle"].clone(), obs["extra"]["targets"]["target_base_pos"].clone())
        env.episode.target_angle += 1.0
        env.episode.target_base_pos += 1.0
        assert torch.equal(info["target_angle"], before[0])
        assert torch.equal(obs["extra"]["targets"]["target_base_pos"], before[1])
    eager.close()
    compiled.close()
    for (obs_a, r_a, hr_a, terms_a, suc_a), (obs_b, r_b, hr_b, terms_b, suc_b) in zip(a, b):
        for side in hands:
            torch.testing.assert_close(obs_b[side], obs_a[side], atol=1e-4, rtol=1e-4)
            torch.testing.assert_close(hr_b[side], hr_a[side], atol=1e-4, rtol=1e-4)
            assert terms_b[side].keys() == terms_a[side].keys()
            for name in terms_a[side]:
                torch.testing.assert_close(terms_b[side][name], terms_a[side][name], atol=1e-4, rtol=1e-4)
        torch.testing.assert_close(r_b, r_a, atol=1e-4, rtol=1e-4)
        assert torch.equal(suc_a, suc_b)


def test_step_math_compiles_after_the_configured_steps_and_falls_back_to_eager(monkeypatch):
    """compile_after_steps keeps short runs eager; a compiler error means eager for good, not a crash."""
    from src.envs import compiled as compiled_mod

    calls = []

    def math(x):
        calls.append("eager")
        return x + 1

    def broken_compile(fn, example_args, gpu):
        def run(*args):
            raise RuntimeError("InvalidCxxCompiler: no working C++ compiler found\nmore detail")

        return run

    monkeypatch.setattr(compiled_mod, "compile_graph", broken_compile)
    monkeypatch.setattr(compiled_mod, "cpp_compiler", lambda: "g++")
    fn = compiled_mod.CompiledOrEager(math, gpu=False, after=2)
    assert [fn(torch.tensor(1.0)) for _ in range(4)] == [2.0] * 4
    assert calls == ["eager"] * 4  # two before compiling, then the failed compile's eager rerun, then eager
    assert not fn.compiled and fn.fallback_reason == "RuntimeError: InvalidCxxCompiler: no working C++ compiler found"

    monkeypatch.setattr(compiled_mod, "cpp_compiler", lambda: None)
    no_compiler = compiled_mod.CompiledOrEager(math, gpu=False)
    assert not no_compiler.compiled and "no C++ compiler" in no_compiler.fallback_reason
    assert no_compiler(torch.tensor(1.0)) == 2.0


@pytest.mark.slow
@pytest.mark.skipif(cpp_compiler() is None, reason="compiling needs a C++ compiler (g++)")
def test_graph_function_matches_eager_and_refuses_inputs_of_another_structure():
    """The traced kernel gives the function's outputs (dicts, dataclass inputs, constants closed
    over, the near-pi branch of the log map taken per element); inputs of another structure than
    the traced ones raise rather than run the wrong kernel."""
    from src.envs.compiled import GraphFunction
    from src.envs.state import SimReadout
    from src.mdp.rotations import axis_rotation, matrix_to_rotvec

    scale = torch.tensor([1.0, 2.0, 3.0])

    def math(r: SimReadout, episode: dict) -> dict:
        rot = axis_rotation(2, r.angle * episode["gain"])
        return {"rotvec": matrix_to_rotvec(rot), "scaled": {"pos": r.base_pos_w * scale + episode["offset"]}}

    def readout(angle: float) -> SimReadout:
        q = {"right": torch.zeros(1, 51)}
        z = torch.zeros(1, 3)
        return SimReadout(z + 1, torch.tensor([[1.0, 0, 0, 0]]), z, z, torch.tensor([angle]), z[:, 0], q, q, z)

    episode = {"gain": torch.ones(1), "offset": torch.full((1, 3), 0.5)}
    fn = GraphFunction(math, (readout(0.3), episode), gpu=False)
    for angle in (0.3, 1.0, 3.14):  # 3.14: near pi, where the eager log map switches method
        got, expected = fn(readout(angle), episode), math(readout(angle), episode)
        torch.testing.assert_close(got["rotvec"], expected["rotvec"])
        torch.testing.assert_close(got["scaled"]["pos"], expected["scaled"]["pos"])
    with pytest.raises(TypeError, match="structure changed"):
        fn(readout(0.3), {**episode, "extra": torch.zeros(1)})


def contact_impulses_per_point(env) -> torch.Tensor:
    """The contact read written plainly: every point of every contact, looked up by link and part."""
    reader = env.contacts
    links = {link: i for (link, part), (row, sign) in reader.row_of.items() if sign > 0 for i in [row // 2]}
    parts = {part: row % 2 for (link, part), (row, sign) in reader.row_of.items() if sign > 0}
    out = torch.zeros(reader.shape)
    for contact in env.scene.px.get_contacts():
        b0, b1 = contact.bodies
        for point in contact.points:
            impulse = torch.as_tensor(point.impulse)
            if b0 in links and b1 in parts:
                out[0, links[b0], parts[b1]] += impulse
            elif b1 in links and b0 in parts:
                out[0, links[b1], parts[b0]] -= impulse
    return out


def test_contact_read_matches_a_per_point_sum():
    """The CPU contact read (one dict lookup per contact) sums the same impulses, with the same signs,
    as a plain loop over every contact point."""
    env = make(hands=("right", "left"))
    env.reset(seed=1)
    gen = torch.Generator().manual_seed(1)
    touched = 0
    for _ in range(40):
        env.step({s: 0.3 * torch.randn(1, 51, generator=gen) for s in env.sides})
        got, expected = env.contacts.read(), contact_impulses_per_point(env)
        torch.testing.assert_close(got, expected, atol=1e-6, rtol=1e-6)
        touched += int(expected.abs().sum() > 0)
    env.close()
    assert touched > 5  # the hands did touch the object: the comparison covered real contacts


def test_prepared_action_math_gives_the_residual_targets_of_spec_section_6():
    """The step's prepared part plus the few ops that wait for the actions give the targets of
    residual_to_targets (current joints as the base, the reference wrist on the part), clipped
    to the limits; where a stage overrides the targets its values win, joint by joint."""
    from src.mdp.control import residual_to_targets, wrist_target_root

    env = make(hands=("right",), residual_base="current")
    env.reset(seed=2)
    gen = torch.Generator().manual_seed(2)
    for _ in range(5):
        env.step({"right": torch.randn(1, 51, generator=gen)})
    out, episode = env._step_outputs(), env.episode.as_dict()
    goal = episode["goals"]["right"]
    wrist_target = wrist_target_root(
        goal["wrist_pos_p"],
        out["part_pos_w"]["right"],
        out["part_rot_w"]["right"],
        episode["root_pos"]["right"],
        episode["root_rot"]["right"],
    )
    kin, math = env.kin["right"], env.action_math
    action = 3 * torch.randn(1, 51, generator=gen)  # large enough to reach some limits
    expected = residual_to_targets(action, env._readout.q["right"], wrist_target, kin.lower, kin.upper, math.scales)
    prepared = out["action_prep"]
    torch.testing.assert_close(math.apply({"right": action}, prepared)["right"], expected, rtol=0, atol=1e-6)
    assert not prepared["right"]["override"].any()  # the policy drives every joint in this stage

    override = torch.zeros(1, 51, dtype=torch.bool)
    override[0, :6] = True  # e.g. the synthesis module's wrist
    held = {"right": {**prepared["right"], "override": override, "override_q": torch.full((1, 51), 0.1)}}
    got = math.apply({"right": action}, held)["right"]
    torch.testing.assert_close(got[:, :6], torch.full((1, 6), 0.1))
    torch.testing.assert_close(got[:, 6:], expected[:, 6:], rtol=0, atol=1e-6)
    env.close()
