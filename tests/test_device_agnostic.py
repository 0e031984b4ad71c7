"""The env's reset and step tensor logic on a device other than the CPU, checked on the CPU.

A GPU env resets inside ``with torch.device("cuda")`` and its tensors live on CUDA, so a tensor made
on the CPU (a draw from the env's CPU generator without ``device=``, a table never moved) crashes
there and nowhere else: "Expected a 'cuda' device type for generator but found 'cpu'" at ManiSkill's
first reset inside ``gym.make`` killed every GPU run before one was made.

Here the same code runs on the ``meta`` device, to which torch applies CUDA's device rules (a CPU
tensor in an op with a meta one raises, a CPU index or 0-d CPU tensor is allowed). A real CPU env
supplies the configuration, references and kinematics; its tensors are rebuilt on meta by its own
``_after_reconfigure``, and the simulator boundary (ManiSkill's batched articulations, the scene,
the GPU contact query) is replaced by stand-ins that hand out meta tensors and check that every
value the env writes to the simulator is on the env's device. The GPU code paths run (the batched
readout, the controller's drive targets, the target upload).
"""

from __future__ import annotations

from collections import defaultdict
from types import SimpleNamespace

import gymnasium as gym
import pytest
import torch
from mani_skill.utils.structs.pose import Pose
from torch.overrides import TorchFunctionMode

import src.envs  # noqa: F401
from src.envs import hand_object
from src.envs.references import ReferenceBank, default_reference_dir

META = torch.device("meta")
#: Envs of the meta twin: two objects alternating, more rows than the CPU env's one.
TWIN_ENVS = 6
TWIN_OBJECTS = ("box", "laptop")


class MetaDevice(TorchFunctionMode):
    """Lets code written for any device run on meta tensors, which have shapes but no data.

    What would read data gets an answer as if the data were unknown: a branch on a meta tensor
    (``bool``, ``item``, ``float``, ``int``) reads False / 0, a copy to the CPU (``cpu()``,
    ``to("cpu")``, ``tolist()``) gives zeros, and ``nonzero`` selects every element, so the code
    behind a mask runs. And it adds the check torch makes on CUDA only: a random draw whose result is
    on another device than its generator raises, with CUDA's message.
    """

    READS = {"__bool__": False, "item": 0, "__float__": 0.0, "__int__": 0, "__index__": 0}

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        name = getattr(func, "__name__", "")
        first = args[0] if args else None
        if isinstance(first, torch.Tensor) and first.is_meta:
            if name in self.READS:
                return self.READS[name]
            if name == "cpu" or (name == "to" and _target_device(args[1:], kwargs) == torch.device("cpu")):
                return torch.zeros(first.shape, dtype=first.dtype)
            if name == "tolist":
                return torch.zeros(first.shape, dtype=first.dtype).tolist()
            if name == "nonzero":
                grid = torch.meshgrid(*[torch.arange(s) for s in first.shape], indexing="ij")
                return torch.stack([g.flatten() for g in grid], -1).to(META)
        out = func(*args, **kwargs)
        generator = kwargs.get("generator")
        if (
            isinstance(generator, torch.Generator)
            and isinstance(out, torch.Tensor)
            and out.device.type != generator.device.type
        ):
            raise RuntimeError(
                f"Expected a '{out.device.type}' device type for generator but found '{generator.device.type}'"
            )
        return out


def _target_device(args, kwargs):
    try:
        device = torch._C._nn._parse_to(*args, **kwargs)[0]
    except (TypeError, RuntimeError):
        return None
    return torch.device(device) if device is not None else None


# ------------------------------------------------------------------ the reference bank
def bank(device=None) -> ReferenceBank:
    refs = ReferenceBank(list(TWIN_OBJECTS), default_reference_dir(), ("articulate", "grasp"), ("right",))
    return refs.to(device) if device is not None else refs


def test_sampling_draws_from_the_cpu_generator_under_any_default_device():
    """The crash of the first GPU reset: under a non-CPU default device the draw must stay on the
    generator's device and the result follow the tables (here left on the CPU)."""
    objects = torch.tensor([0, 1, 1, 0, 1])
    refs = bank()  # built at env init, outside the reset's device context
    expected = refs.sample(objects, generator=torch.Generator().manual_seed(3))
    with MetaDevice(), torch.device(META):
        got = refs.sample(objects, generator=torch.Generator().manual_seed(3))
    assert got.device.type == "cpu"
    torch.testing.assert_close(got, expected)  # the same stream as without the default device


def test_sampling_on_moved_tables_returns_indices_on_their_device():
    refs = bank(META)
    with MetaDevice(), torch.device(META):
        for kind in (None, "grasp", "articulate"):
            got = refs.sample(torch.tensor([0, 1, 0], device=META), generator=torch.Generator(), kind=kind)
            assert got.device == META and got.shape == (3,) and got.dtype == torch.long


def test_sampling_still_names_an_object_without_references_of_the_kind(tmp_path):
    from src.references.schema import load_references, save_references

    for name in TWIN_OBJECTS:  # the laptop keeps only its articulation references
        refs = load_references(default_reference_dir() / "train" / f"{name}.json")
        save_references(tmp_path / "train" / f"{name}.json", [r for r in refs if name == "box" or r.kind != "grasp"])
    refs = ReferenceBank(list(TWIN_OBJECTS), tmp_path, ("articulate", "grasp"), ("right",))
    assert refs.sample(torch.tensor([0, 0]), generator=torch.Generator(), kind="grasp").shape == (2,)
    with pytest.raises(ValueError, match=r"no 'grasp' reference for objects \['laptop'\]"):
        refs.sample(torch.tensor([0, 1]), generator=torch.Generator(), kind="grasp")


# ------------------------------------------------------------------ the env on the meta device
class Boundary:
    """What a ManiSkill articulation on the GPU backend gives the env (batched tensors) and takes from it."""

    def __init__(self, name: str, num_envs: int, dof: int, writes: list):
        self.name, self.n, self.max_dof, self.writes = name, num_envs, dof, writes
        self.pose = Pose.create_from_pq(torch.zeros(num_envs, 3, device=META), torch.zeros(num_envs, 4, device=META))
        self.root_linear_velocity = self.root_angular_velocity = torch.zeros(num_envs, 3, device=META)
        self.qpos = self.qvel = torch.zeros(num_envs, dof, device=META)
        self.links_map = defaultdict(object)
        self._objs = [object()]

    def get_qpos(self):
        return self.qpos

    def get_qvel(self):
        return self.qvel

    def _write(self, what: str, value) -> None:
        tensor = value.raw_pose if isinstance(value, Pose) else value
        assert isinstance(tensor, torch.Tensor) and tensor.device == META, (
            f"{self.name}.{what} got a tensor on {getattr(tensor, 'device', type(tensor))}, not the env's device"
        )
        self.writes.append(f"{self.name}.{what}")

    def set_root_pose(self, pose):
        self._write("set_root_pose", pose)

    def set_qpos(self, value):
        self._write("set_qpos", value)

    def set_qvel(self, value):
        self._write("set_qvel", value)

    def set_root_linear_velocity(self, value):
        self._write("set_root_linear_velocity", value)

    def set_root_angular_velocity(self, value):
        self._write("set_root_angular_velocity", value)


class Contacts:
    """The batched GPU contact query: (N, links, parts, 3) impulses."""

    def __init__(self, scene, links, parts):
        self.shape = (scene.num_envs, len(links), len(parts), 3)

    def read(self):
        return torch.zeros(self.shape, device=META)


def meta_twin(env, monkeypatch, writes: list):
    """``env`` (a CPU env) turned into a TWIN_ENVS-env GPU-backend env on the meta device."""
    n = TWIN_ENVS
    uploads = []
    scene = SimpleNamespace(
        gpu_sim_enabled=True,
        device=META,
        num_envs=n,
        actors={},
        articulations={},
        step=lambda: None,
        _gpu_fetch_all=lambda: None,
        _gpu_apply_all=lambda: None,
        px=SimpleNamespace(gpu_apply_articulation_target_position=lambda: uploads.append(1)),
    )
    agents = []
    for side in env.sides:
        robot = Boundary(f"{side}_hand", n, 51, writes)
        controller = SimpleNamespace(set_drive_targets=lambda t, r=robot: r._write("set_drive_targets", t))
        agents.append(SimpleNamespace(robot=robot, controller=controller))
    monkeypatch.setattr(hand_object, "GpuContactReader", Contacts)
    for key, value in dict(
        scene=scene,
        obj=Boundary("object", n, 1, writes),
        device=META,
        num_envs=n,
        env_object_names=[TWIN_OBJECTS[i % 2] for i in range(n)],
        agent=SimpleNamespace(agents=agents) if len(agents) > 1 else agents[0],
    ).items():
        monkeypatch.setattr(env, key, value)
    with MetaDevice():
        env._after_reconfigure({})
    return env, uploads


def on_meta(tree, path="info") -> list[str]:
    """Paths of the tensors in a nested dict that are not on the meta device."""
    if isinstance(tree, dict):
        return [p for k, v in tree.items() for p in on_meta(v, f"{path}[{k!r}]")]
    return [f"{path}: {tree.device}"] if isinstance(tree, torch.Tensor) and tree.device != META else []


TASKS = {  # id: env id, kwargs, the dynamic task's composed sequence (its stage machine)
    "articulate": ("ArtiGrasp-Articulate-v1", {"hands": ("right",)}, False),
    "grasp": ("ArtiGrasp-Grasp-v1", {"hands": ("right", "left"), "fix_base": False}, False),
    "dynamic": ("ArtiGrasp-Dynamic-v1", {"hands": ("right", "left"), "fix_base": False}, False),
    "dynamic-composed": ("ArtiGrasp-Dynamic-v1", {"hands": ("right", "left"), "fix_base": False}, True),
}


@pytest.mark.parametrize("task, kwargs, compose", TASKS.values(), ids=TASKS.keys())
def test_reset_and_step_run_on_a_non_cpu_device(task, kwargs, compose, monkeypatch):
    extra = {}
    if compose:
        extra["sequence"] = {"compose": True}  # merged into the dynamic task's sequence
    env = gym.make(task, num_envs=1, sim_backend="physx_cpu", objects=TWIN_OBJECTS, **kwargs, **extra).unwrapped
    env.reset(seed=0)
    real = dict(scene=env.scene, obj=env.obj, agent=env.agent)
    writes: list[str] = []
    try:
        twin, uploads = meta_twin(env, monkeypatch, writes)
        n = TWIN_ENVS
        with MetaDevice():
            twin._clear_sim_state()
            twin._initialize_episode(torch.arange(n, device=META), {})
            info = twin.evaluate()
            obs = twin._get_obs_extra(info)
            reward = twin.compute_dense_reward(None, None, info)
            for _ in range(2):  # a control step, then the stage machine on its outputs
                twin._step_action({s: torch.zeros(n, 51, device=META) for s in twin.sides})
                info = twin.evaluate()
            twin._initialize_episode(torch.tensor([1, 4], device=META), {})  # a partial reset
            info = twin.evaluate()
        assert not on_meta(info) and not on_meta(obs, "obs") and reward.device == META
        assert info["success"].shape == (n,) and obs[twin.sides[0]].shape[0] == n
        for side in twin.sides:
            assert {f"{side}_hand.set_root_pose", f"{side}_hand.set_qpos", f"{side}_hand.set_drive_targets"} <= set(
                writes
            )
        assert {"object.set_root_pose", "object.set_qpos"} <= set(writes)
        assert uploads, "the step uploaded no drive targets"
    finally:
        monkeypatch.undo()
        for key, value in real.items():
            setattr(env, key, value)
        env.close()
