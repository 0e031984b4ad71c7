"""Packed tensors (src.envs.packing): the episode's tensors are views of the buffers the compiled
step math takes, so a write in place reaches it and a replaced tensor is caught."""

from __future__ import annotations

import pytest
import torch

from src.envs.episodes import EpisodeTensors
from src.envs.packing import pack_in_place
from src.envs.state import SimReadout


def test_packing_keeps_the_tensors_and_their_values_and_writes_reach_the_buffers():
    a, b = torch.arange(6.0).reshape(2, 3), torch.tensor([3, 4])
    tree = {"a": a, "inner": {"b": b, "none": None, "scale": 0.5}, "again": a}
    before = {"a": a.clone(), "b": b.clone()}
    layout, buffers = pack_in_place(tree)
    assert tree["a"] is a and tree["inner"]["b"] is b  # the same objects, now views
    assert [buf.dtype for buf in buffers] == [torch.float32, torch.int64]
    assert buffers[0].numel() == 6  # `a` appears twice and is packed once
    torch.testing.assert_close(a, before["a"])
    torch.testing.assert_close(b, before["b"])
    a[1, 2] = 42.0
    b += 1
    unpacked = layout.unpack(buffers)
    assert float(unpacked["a"][1, 2]) == 42.0 and float(unpacked["again"][1, 2]) == 42.0
    assert unpacked["inner"]["b"].tolist() == [4, 5]
    assert unpacked["inner"]["none"] is None and unpacked["inner"]["scale"] == 0.5
    assert layout.replaced(tree, buffers) == []
    tree["inner"]["b"] = torch.tensor([9, 9])  # replaced, not written into: the buffers cannot see it
    assert layout.replaced(tree, buffers) == ["['inner']['b']"]


def test_episode_tensors_refuse_a_new_tensor_and_name_a_replaced_one():
    ep = EpisodeTensors(("right",), 2, "cpu", mass_top=[0.1, 0.2], mass_bottom=[1.0, 2.0])
    ep.target_angle[1] = 0.7  # rows in place: what the env does
    ep.stage_steps += 1  # in place too
    ep.check_packed()
    view = ep.layout.unpack(ep.buffers)
    assert view["target_angle"].tolist() == pytest.approx([0.0, 0.7])
    assert view["stage_steps"].tolist() == [1, 1] and view["mass_top"].tolist() == pytest.approx([0.1, 0.2])
    with pytest.raises(AttributeError, match="target_angle"):
        ep.target_angle = torch.ones(2)
    ep.goals["right"]["part"] = torch.ones(2, dtype=torch.long)
    with pytest.raises(RuntimeError, match=r"\['goals'\]\['right'\]\['part'\]"):
        ep.check_packed()


def test_readout_flat_form_round_trips_for_two_hands():
    n, sides = 3, ("right", "left")
    gen = torch.Generator().manual_seed(0)
    readout = SimReadout(
        torch.randn(n, 3, generator=gen),
        torch.randn(n, 4, generator=gen),
        torch.randn(n, 3, generator=gen),
        torch.randn(n, 3, generator=gen),
        torch.randn(n, generator=gen),
        torch.randn(n, generator=gen),
        {s: torch.randn(n, 51, generator=gen) for s in sides},
        {s: torch.randn(n, 51, generator=gen) for s in sides},
        torch.randn(n, 32, 2, 3, generator=gen),
    )
    flat = readout.flatten()
    assert flat.shape == (n, SimReadout.width(2))
    back = SimReadout.unflatten(flat, sides)
    for name in ("base_pos_w", "base_quat_w", "base_linvel_w", "base_angvel_w", "angle", "angle_vel", "impulses"):
        torch.testing.assert_close(getattr(back, name), getattr(readout, name), rtol=0, atol=0)
    for s in sides:
        torch.testing.assert_close(back.q[s], readout.q[s], rtol=0, atol=0)
        torch.testing.assert_close(back.qd[s], readout.qd[s], rtol=0, atol=0)


def test_the_cpu_reader_and_the_batched_reader_give_the_same_flat_readout():
    """The CPU reader builds the flat form itself, column by column; the GPU path flattens
    ManiSkill's batched views. Both run on a CPU env: they must agree column for column."""
    import gymnasium as gym

    import src.envs  # noqa: F401
    from src.envs.state import read_sim_batched

    env = gym.make(
        "ArtiGrasp-Articulate-v1", num_envs=1, hands=("right", "left"), objects=("box",), fix_base=False
    ).unwrapped
    env.reset(seed=0)
    gen = torch.Generator().manual_seed(0)
    for _ in range(15):
        env.step({s: 0.3 * torch.randn(1, 51, generator=gen) for s in env.sides})
    env._contacts_valid[:] = True
    cpu, batched = env._cpu_reader.read(), read_sim_batched(env)
    env.close()
    assert cpu.shape == batched.shape == (1, SimReadout.width(2))
    torch.testing.assert_close(cpu, batched, rtol=1e-6, atol=1e-6)
