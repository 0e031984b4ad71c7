"""The GPU backend (physx_cuda): batched sub-scenes, per-env rows, partial resets, two GPU envs, CPU parity.

Skipped where torch sees no CUDA device (CI, the developers' machines). Run on a GPU machine with
``python -m pytest -m gpu tests/test_gpu.py`` or ``bash scripts/gpu_check.sh`` (docs/gpu.md).

Each test is meant to see a wrong env order: different objects or offsets per env, checked row
by row, and more than 16 envs (a small batch can hide a reshape that only breaks at larger N).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import torch

import src.envs  # noqa: F401
from src.assets.registry import PROCEDURAL_OBJECTS, object_asset
from src.mdp.features import feature_dim

REPO = Path(__file__).resolve().parents[1]
HAS_CUDA = torch.cuda.is_available()

pytestmark = [pytest.mark.gpu, pytest.mark.skipif(not HAS_CUDA, reason="needs a CUDA device (physx_cuda)")]


def _enable_gpu_before_any_cpu_engine() -> None:
    """SAPIEN's enable_gpu() refuses once a CPU PhysX engine exists in the process. pytest imports
    every test module before it runs any test, so enabling it here lets these tests run after CPU
    env tests in one session (the CPU envs work on a GPU-enabled engine). The env's own check
    (src.envs.physx_gpu): the PhysX GPU library in place, else one line saying how to get it."""
    if HAS_CUDA:
        from src.envs.physx_gpu import prepare_gpu_backend

        prepare_gpu_backend("physx_cuda")


_enable_gpu_before_any_cpu_engine()

#: Envs per batched test: above 16 on purpose.
N = 24

#: Same seeded episode on both backends. Right after the reset both read the same initial state, so
#: the features agree to float32 round-off; after that the two PhysX solvers (CPU TGS vs GPU TGS,
#: different contact generation order) drift apart, so the rollout is compared loosely.
RESET_FEATURE_ATOL = 1e-4
ROLLOUT_STEPS = 60
ROLLOUT_JOINT_ATOL = 0.05  # rad, finger joints after ROLLOUT_STEPS steps holding the reference
ROLLOUT_ANGLE_ATOL = 0.05  # rad, lid angle
ROLLOUT_REWARD_RTOL, ROLLOUT_REWARD_ATOL = 0.15, 0.2  # the reward is a signed sum and can be near 0
#: One GPU scene against its twin fed the same inputs: only float round-off between islands.
TWIN_JOINT_ATOL = 2e-3  # rad
SETTLE_Z_ATOL = 0.004  # m: a free object left alone stays at its rest height (the closest two differ by 8 mm)
PINNED = {"reference_index": 0, "target_angle": 1.0, "noise": False}


def make(backend: str, num_envs: int, **kw):
    kw.setdefault("hands", ("right",))
    kw.setdefault("objects", ("box",))
    return gym.make("ArtiGrasp-Articulate-v1", num_envs=num_envs, sim_backend=backend, **kw).unwrapped


def test_batched_envs_with_different_objects_step_and_stay_finite():
    names = list(PROCEDURAL_OBJECTS)
    env = make("physx_cuda", 3 * len(names), hands=("right", "left"), objects=names, fix_base=False)
    obs, _ = env.reset(seed=0)
    assert env.num_envs > 16
    assert env.env_object_names == names * 3  # sub-scene i holds objects[i % len(objects)]
    expected_top = torch.tensor([object_asset(n, "procedural").mass_top for n in env.env_object_names])
    torch.testing.assert_close(env.episode.mass_top.cpu(), expected_top)
    gen = torch.Generator().manual_seed(0)
    for _ in range(30):
        action = {s: torch.randn(env.num_envs, 51, generator=gen).to(env.device) for s in env.sides}
        obs, reward, _, _, info = env.step(action)
    for side in env.sides:
        assert obs["extra"][side].shape == (env.num_envs, feature_dim(True))
        assert obs["extra"][side].device.type == "cuda"
        assert torch.isfinite(obs["extra"][side]).all()
    assert torch.isfinite(reward).all() and not info["fail"].any()
    # One state-dict entry for the merged object, not one per sub-scene.
    assert "object" in env.get_state_dict()["articulations"]
    assert not any(k.startswith("object-") for k in env.get_state_dict()["articulations"])
    env.close()


def test_each_env_row_holds_its_own_object():
    """Free objects left alone settle at their own rest height: row i must be env i's object.

    The merged view's rows follow the order of the articulations it merges; were they out of env
    order, row i would place (and read) another sub-scene's object, which would then fall to or
    be pushed up to that object's own rest height.
    """
    names = list(PROCEDURAL_OBJECTS)
    # Hands start 50 cm out and hold still there, clear of every object.
    init = {"pregrasp_offset": 0.5}  # merged into the task's init
    env = make("physx_cuda", N, objects=names, fix_base=False, init=init)
    env.reset(seed=0)
    assert [o.name for o in env.obj._objs] == [f"scene-{i}_object-{i}" for i in range(N)]
    rest_z = torch.tensor([object_asset(n, "procedural").rest_z for n in env.env_object_names])
    for _ in range(50):
        env.step(None)  # no action: the hands hold their start pose
    z = env.obj.pose.p[:, 2].cpu()
    bad = [
        (i, env.env_object_names[i], float(z[i]), float(rest_z[i]))
        for i in range(N)
        if abs(z[i] - rest_z[i]) > SETTLE_Z_ATOL
    ]
    assert not bad, f"rows whose object is not at its rest height (row, object, z, rest z): {bad}"
    env.close()


def test_each_env_row_holds_its_own_contacts_and_hand():
    """Hands hold the reference on the lid in most envs; in every third env, starting at 1, the
    hand is lifted 30 cm. Contacts and wrist heights must follow that pattern row by row."""
    env = make("physx_cuda", N, residual_base="reference")
    env.reset(seed=0, options=PINNED)
    lifted = torch.arange(N) % 3 == 1
    # The wrist translation residual is in the hand's root frame: 30 cm up in the world, in it.
    up_root = env.episode.root_rot["right"].transpose(-1, -2).cpu() @ torch.tensor([0.0, 0.0, 0.30])
    action = torch.zeros(N, 51)
    action[lifted, 0:3] = up_root[lifted] / env.action_scales.wrist_translation
    action = action.to(env.device)
    for _ in range(ROLLOUT_STEPS):
        _, _, _, _, info = env.step({"right": action})
    state = env.current_state.hands["right"]
    touching = (state.contact_impulse > 0).any(-1).cpu()
    wrist_z = state.wrist_pos_w[:, 2].cpu()
    assert not touching[lifted].any(), (
        f"lifted envs with contacts: {torch.nonzero(touching & lifted).flatten().tolist()}"
    )
    assert touching[~lifted].all(), (
        f"holding envs without contacts: {torch.nonzero(~touching & ~lifted).flatten().tolist()}"
    )
    assert wrist_z[lifted].min() > wrist_z[~lifted].max() + 0.2, wrist_z.tolist()
    env.close()


def test_step_after_partial_reset_matches_a_fresh_episode_and_leaves_the_rest_alone():
    """Two GPU envs in one process (also what phase 1 with two hands builds): ``a`` and its twin
    ``b`` run the same episode; then ``a`` resets envs 1 and 5 and both step on. Kept rows of ``a``
    must match ``b``; reset rows must repeat what their first steps were."""
    a, b = make("physx_cuda", N), make("physx_cuda", N)
    assert a.scene.px is not b.scene.px
    for env in (a, b):
        env.reset(seed=0, options=PINNED)
    gen = torch.Generator().manual_seed(1)
    first = [torch.randn(N, 51, generator=gen) for _ in range(20)]
    q_at_10 = None
    for t, act in enumerate(first):
        for env in (a, b):
            env.step({"right": act.to(env.device)})
        if t == 9:
            q_at_10 = a.current_state.hands["right"].q.cpu().clone()
    chosen = torch.tensor([1, 5])
    kept = torch.tensor([i for i in range(N) if i not in (1, 5)])
    a.reset(options={"env_idx": chosen.to(a.device), **PINNED})
    q_reset = a.current_state.hands["right"].q.cpu()
    torch.testing.assert_close(q_reset[chosen], a.episode.hold_q["right"][chosen.to(a.device)].cpu(), atol=1e-4, rtol=0)
    assert a._elapsed_steps[chosen.to(a.device)].eq(0).all() and a._elapsed_steps[kept.to(a.device)].eq(20).all()
    for t in range(10):
        act = torch.randn(N, 51, generator=gen)
        act[chosen] = first[t][chosen]  # the reset envs replay their first 10 actions
        for env in (a, b):
            env.step({"right": act.to(env.device)})
    qa, qb = a.current_state.hands["right"].q.cpu(), b.current_state.hands["right"].q.cpu()
    torch.testing.assert_close(qa[kept], qb[kept], atol=TWIN_JOINT_ATOL, rtol=0)
    torch.testing.assert_close(qa[chosen], q_at_10[chosen], atol=TWIN_JOINT_ATOL, rtol=0)
    assert torch.isfinite(qa).all()
    a.close()
    b.close()


def test_phase1_with_two_hands_trains_both_gpu_envs_in_one_process():
    from src.rl.curriculum import phases_from_config
    from src.train import build_runner
    from tests.conftest import compose_cfg

    cfg = compose_cfg(
        ["experiment=smoke", "sim=gpu", "sim.num_envs=32", "task.hands=[right,left]", "curriculum=phase1"]
    )
    runner = build_runner(cfg, phases_from_config(cfg)[0])
    assert [g.sides for g in runner.groups] == [("right",), ("left",)]
    stats = []
    runner.learn(1, lambda it, s: stats.append(s))
    assert stats and all(
        torch.isfinite(torch.as_tensor(v)).all()
        for v in stats[-1].values()
        if isinstance(v, (int, float, torch.Tensor))
    )
    for group in runner.groups:
        group.close()


def _pinned_episode(backend: str, num_envs: int):
    env = make(backend, num_envs, residual_base="reference")
    obs, _ = env.reset(seed=0, options=PINNED)
    first = obs["extra"]["right"][0].cpu()
    zeros = torch.zeros(num_envs, 51, device=env.device)
    for _ in range(ROLLOUT_STEPS):
        _, reward, _, _, info = env.step({"right": zeros})
    out = dict(
        first=first.tolist(),
        q=env.current_state.hands["right"].q[0].cpu().tolist(),
        angle=float(info["angle"][0]),
        reward=float(reward[0]),
        contact=float(info["reward_terms"]["right"]["reward/contact_fraction"][0]),
    )
    env.close()
    return out


def cpu_episode_in_a_fresh_process() -> dict:
    """The CPU half of the parity test, in a process that never touches the GPU (no test order)."""
    code = (
        "import json; from tests.test_gpu import _pinned_episode; "
        "print('RESULT', json.dumps(_pinned_episode('physx_cpu', 1)))"
    )
    env = {**os.environ, "CUDA_VISIBLE_DEVICES": ""}
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT ") :])


def test_cpu_and_gpu_run_the_same_seeded_episode():
    """Same reference, target and zero residuals on both backends (tolerances above)."""
    gpu = _pinned_episode("physx_cuda", 4)
    cpu = cpu_episode_in_a_fresh_process()
    t = torch.tensor
    torch.testing.assert_close(t(gpu["first"]), t(cpu["first"]), atol=RESET_FEATURE_ATOL, rtol=0)
    torch.testing.assert_close(t(gpu["q"][6:]), t(cpu["q"][6:]), atol=ROLLOUT_JOINT_ATOL, rtol=0)
    assert abs(gpu["angle"] - cpu["angle"]) < ROLLOUT_ANGLE_ATOL
    assert gpu["reward"] == pytest.approx(cpu["reward"], rel=ROLLOUT_REWARD_RTOL, abs=ROLLOUT_REWARD_ATOL)
    # Both backends' contact readers see the fingertips on the lid (the batched GPU query included).
    assert cpu["contact"] > 0 and gpu["contact"] > 0
