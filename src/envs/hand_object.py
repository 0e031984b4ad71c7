"""HandObjectEnv: one or two MANO-topology hands and one articulated object on a table.

The shared base of the grasp, articulate and dynamic tasks (ManiSkill ``BaseEnv``). Subclasses set
``task_kind`` and ``part_name``, implement ``_success`` and may override ``_sample_target_angle``;
everything else — scene, references, residual actions, features and reward terms — lives here or
in ``src.mdp``. ``evaluate()`` feeds both the reward and the success flag.

Observations (``obs_mode="state_dict"``): ``obs["extra"][side]`` is the (N, 276) feature vector of
each hand (``src.mdp.features``). Actions: a dict ``{side: (N, 51)}`` of residuals, or one
(N, 51·H) tensor in ``self.sides`` order. ``info["hand_reward"][side]`` is each hand's reward, which
is what the per-hand learners train on; the env's scalar reward is their sum.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import sapien
import torch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.utils.structs.pose import Pose
from mani_skill.utils.structs.types import DefaultMaterialsConfig, GPUMemoryConfig, SceneConfig, SimConfig

from src.assets.hand import (TIP_KEYPOINT_INDICES, canonical_to_sapien_index, check_side, contact_link_names,
                             open_hand_geometry, sapien_to_canonical_index)
from src.assets.registry import object_asset
from src.envs.agents import OPEN_HAND_URDF, HandGains, make_hand_agent
from src.envs.gpu import apply_drive_targets, clear_sim_state
from src.envs.references import ReferenceBank, default_reference_dir
from src.envs.scene import (CpuContactReader, GpuContactReader, build_table, closed_centre, filter_hand_collisions,
                            load_objects)
from src.envs.state import CpuSimReader, EnvState, read_sim_batched, state_from_readout
from src.envs.step_math import ActionMath, StepMath
from src.mdp.control import ActionScales
from src.mdp.kinematics import HandKinematics
from src.mdp.rotations import matrix_to_quat, quat_to_matrix
from src.mdp.terms import RewardTerms

DEFAULT_REWARD_WEIGHTS = dict(
    keypoint_position=3.0, pose_error=0.2, contact_fraction=1.5, contact_impulse=1.5,
    wrist_velocity=0.5, object_velocity=0.2, angle_error=1.5, base_displacement=0.2,
)
DEFAULT_INIT = dict(
    pregrasp_offset=0.10,  # m, along object centre → wrist, z halved
    finger_scale=0.3,  # initial fingers = finger_scale × reference
    noise_xy=0.02, noise_z=0.01, noise_joint=0.05,  # phase-1 noise (z is a fixed +1 cm, as in the official code)
    inactive_offset=0.30,  # m: where hands a reference does not use are parked
)


#: Stages of a control step timed in ``HandObjectEnv.stage_seconds``.
STAGES = ("read", "step_math", "action_math", "drive_targets", "physics")


class HandObjectEnv(BaseEnv):
    SUPPORTED_OBS_MODES = ("state_dict", "state", "none")
    SUPPORTED_REWARD_MODES = ("dense", "normalized_dense", "none")
    task_kind = "articulate"
    part_name = "top"  # the part the hands act on; grasp tasks use "bottom"

    def __init__(
        self,
        *args,
        hands: Sequence[str] = ("right",),
        objects: Sequence[str] | str = ("box",),
        object_source: str = "procedural",
        fix_base: bool = True,
        reference_dir: str | None = None,
        hand_urdfs: dict | None = None,
        hand_length: float = 0.19,
        hand_geometry_files: dict | None = None,
        gains: dict | None = None,
        action_scales: dict | None = None,
        residual_base: str = "current",
        reward_weights: dict | None = None,
        reward_clip: float | None = 10.0,
        impulse_cap_per_kg: float = 5.0,
        keypoint_tip_ratio: float = 4.0,
        articulation_features: bool = True,
        init: dict | None = None,
        target_angle_range: Sequence[float] = (0.5, 1.5),
        friction: float = 1.0,
        solver_position_iterations: int = 20,
        compile_step_math: bool = False,
        **kwargs,
    ):
        self.sides = tuple(check_side(s) for s in hands)
        if len(set(self.sides)) != len(self.sides) or not self.sides:
            raise ValueError(f"hands must be a non-empty list of distinct sides from ('right', 'left'), got {list(hands)}")
        self.object_names = [objects] if isinstance(objects, str) else list(objects)
        self.object_source = object_source
        self.fix_base = bool(fix_base)
        self.assets = {name: object_asset(name, object_source) for name in dict.fromkeys(self.object_names)}
        self.reference_dir = reference_dir or str(default_reference_dir(object_source))
        self.hand_urdfs = {s: str((hand_urdfs or {}).get(s, OPEN_HAND_URDF[s])) for s in self.sides}
        self.hand_length = hand_length
        # A hand other than the open one (e.g. the MANO hand built by `python -m src.prepare`) ships
        # its FK geometry as JSON beside its URDF; the open hand's is computed from hand_length.
        self.hand_geometry_files = {s: str(p) for s, p in (hand_geometry_files or {}).items()}
        self.gains = HandGains(**(gains or {}))
        self.action_scales = ActionScales(**(action_scales or {}))
        if residual_base not in ("current", "reference"):
            raise ValueError(f"residual_base={residual_base!r}: choose 'current' (paper: residuals on the current "
                             "joints) or 'reference' (residuals on the reference pose)")
        self.residual_base = residual_base
        self.reward_terms = RewardTerms({**DEFAULT_REWARD_WEIGHTS, **(reward_weights or {})}, clip=reward_clip)
        self.impulse_cap_per_kg = impulse_cap_per_kg
        self.keypoint_tip_ratio = keypoint_tip_ratio
        self.articulation_features = articulation_features
        self.init_cfg = {**DEFAULT_INIT, **(init or {})}
        unknown = set(self.init_cfg) - set(DEFAULT_INIT)
        if unknown:
            raise ValueError(f"unknown init options {sorted(unknown)}; known: {sorted(DEFAULT_INIT)}")
        self.target_angle_range = tuple(float(x) for x in target_angle_range)
        self.friction = friction
        self.solver_position_iterations = solver_position_iterations
        self.compile_step_math = bool(compile_step_math)
        # Wall seconds per stage of a control step, summed over the env's life (the benchmark's
        # breakdown; "physics" is its raw-simulation time). CPU wall time: on GPU, kernels are
        # asynchronous, so a stage shows its launch cost unless something syncs inside it.
        self.stage_seconds = dict.fromkeys(STAGES, 0.0)
        # CPU generator of every episode draw (see reset): the same stream on the CPU and GPU backends.
        self.episode_generator = torch.Generator().manual_seed(0)
        self.bank = ReferenceBank(self.object_names, self.reference_dir, self.task_kind, self.sides)
        agent_classes = tuple(make_hand_agent(s, self.hand_urdfs[s], self.gains) for s in self.sides)
        # More objects than sub-scenes (a CPU env holds one): rebuild the scene at every reset,
        # cycling through the objects, so every object is trained on.
        self._scene_builds = 0
        if len(self.object_names) > int(kwargs.get("num_envs", 1)):
            kwargs.setdefault("reconfiguration_freq", 1)
        kwargs.setdefault("obs_mode", "state_dict")
        kwargs.setdefault("reward_mode", "dense")
        kwargs.setdefault("render_backend", "none")
        super().__init__(*args, robot_uids=agent_classes, **kwargs)

    # ------------------------------------------------------------------ configuration
    @property
    def _default_sim_config(self):
        return SimConfig(
            sim_freq=400,
            control_freq=100,
            spacing=3,
            scene_config=SceneConfig(solver_position_iterations=self.solver_position_iterations),
            default_materials_config=DefaultMaterialsConfig(static_friction=self.friction, dynamic_friction=self.friction),
            gpu_memory_config=GPUMemoryConfig(max_rigid_contact_count=2**21, max_rigid_patch_count=2**19,
                                              found_lost_pairs_capacity=2**26),
        )

    @property
    def hand_agents(self) -> dict:
        agents = self.agent.agents if len(self.sides) > 1 else [self.agent]
        return dict(zip(self.sides, agents))

    @property
    def substep_dt(self) -> float:
        return 1.0 / self._sim_freq

    # ------------------------------------------------------------------ reconfigure
    def _load_agent(self, options: dict):
        far = [sapien.Pose(p=[0.0, (-0.5 if s == "right" else 0.5), 0.4]) for s in self.sides]
        super()._load_agent(options, far)

    def _load_scene(self, options: dict):
        self.table = build_table(self.scene)
        k = self._scene_builds * self.num_envs
        self.env_object_names = [self.object_names[(k + i) % len(self.object_names)] for i in range(self.num_envs)]
        self._scene_builds += 1
        self.obj = load_objects(self.scene, [self.assets[n] for n in self.env_object_names], self.fix_base)
        for joint in self.obj.get_active_joints():
            # SAPIEN ignores URDF joint friction and would leave PhysX's default 0.05 on the hinge.
            joint.set_friction(0.0)
        for side, agent in self.hand_agents.items():
            filter_hand_collisions(agent.robot, side)

    def _after_reconfigure(self, options: dict):
        dev = self.device
        self.kin = {s: HandKinematics(self._hand_geometry(s), dev) for s in self.sides}
        self.bank.to(dev)
        self.env_object_index = torch.tensor([self.bank.object_index(n) for n in self.env_object_names], device=dev)
        asset_list = [self.assets[n] for n in self.env_object_names]
        self.mass_top = torch.tensor([a.mass_top for a in asset_list], device=dev)
        self.mass_bottom = torch.tensor([a.mass_bottom for a in asset_list], device=dev)
        self.rest_pos = torch.tensor([[0.0, 0.0, a.rest_z] for a in asset_list], device=dev)
        self.rest_rot = quat_to_matrix(torch.tensor([a.rest_quat_wxyz for a in asset_list], dtype=torch.float32, device=dev))
        self.object_centre_c = torch.tensor([closed_centre(a) for a in asset_list], dtype=torch.float32, device=dev)
        self.angle_limits = torch.tensor([a.limits for a in asset_list], dtype=torch.float32, device=dev)
        keypoint_scale = torch.ones(21, device=dev)
        keypoint_scale[list(TIP_KEYPOINT_INDICES)] = self.keypoint_tip_ratio
        self.keypoint_scale = keypoint_scale
        n = self.num_envs
        self.ref_index = torch.zeros(n, dtype=torch.long, device=dev)
        self.target_angle = torch.zeros(n, device=dev)
        self.init_angle = torch.zeros(n, device=dev)
        self.base_pos_init = self.rest_pos.clone()
        self.root_pos = {s: torch.zeros(n, 3, device=dev) for s in self.sides}
        self.root_rot = {s: torch.eye(3, device=dev).repeat(n, 1, 1) for s in self.sides}
        self.hold_q = {s: torch.zeros(n, 51, device=dev) for s in self.sides}
        self.goals = {}
        self.max_opening = torch.zeros(n, device=dev)
        links = [self.hand_agents[s].robot.links_map[name] for s in self.sides for name in contact_link_names(s)]
        parts = [self.obj.links_map["top"], self.obj.links_map["bottom"]]
        if self.gpu_sim_enabled:
            self.contacts = GpuContactReader(self.scene, links, parts)
        else:
            self.contacts = CpuContactReader(self.scene, links, parts)
            self._cpu_joints = {}
            for s in self.sides:
                active = self.hand_agents[s].robot._objs[0].get_active_joints()
                self._cpu_joints[s] = [active[i] for i in sapien_to_canonical_index(s)]
        # SAPIEN orders active joints level by level across the tree; everything here uses the
        # canonical MANO order of src.assets.hand.joint_names, converted at the simulator boundary.
        self.to_canonical = {s: torch.as_tensor(sapien_to_canonical_index(s), device=dev) for s in self.sides}
        self.to_sapien = {s: torch.as_tensor(canonical_to_sapien_index(s), device=dev) for s in self.sides}
        self._cpu_reader = None if self.gpu_sim_enabled else CpuSimReader(self)
        self._contacts_valid = torch.zeros(n, dtype=torch.bool, device=dev)
        self.step_math = StepMath(self.sides, self.kin, self.reward_terms, self.part_name, self.fix_base,
                                  self.articulation_features, self.impulse_cap_per_kg, self.keypoint_scale)
        self.action_math = ActionMath(self.sides, self.kin, self.action_scales, self.residual_base)
        self._step_fn = self.step_math
        if self.compile_step_math:
            # On CPU the kernels are cheap and the Python wrapper around them is not (a hundred
            # buffer views per call): a C++ wrapper halves the call (190 -> 110 us on one env).
            # The action math is a few ops: compiled, it measured no faster than eager. Static
            # shapes: num_envs is fixed for the env's life, partial resets only write into tensors.
            options = {} if self.gpu_sim_enabled else {"cpp_wrapper": True}
            self._step_fn = torch.compile(self.step_math, dynamic=False, fullgraph=True, options=options)
        self._step_out: dict | None = None

    def _hand_geometry(self, side: str):
        path = self.hand_geometry_files.get(side)
        if path is None:
            return open_hand_geometry(side, self.hand_length)
        from src.assets.hand import load_hand_geometry

        return load_hand_geometry(path)

    # ------------------------------------------------------------------ episodes
    def _clear_sim_state(self):
        # The per-sub-scene objects are cleared through their merged view (src.envs.gpu).
        clear_sim_state(self.scene, [self.obj])

    def reset(self, seed=None, options=None):
        # Episode randomness (reference, target angle, initial-pose noise) comes from the env's own
        # generator, seeded here: the global torch RNG is the policy's, and was unseeded when the
        # trainer built its envs, which made seeded runs differ.
        if seed is not None:
            self.episode_generator.manual_seed(int(torch.as_tensor(seed).reshape(-1)[0]))
        return super().reset(seed=seed, options=options)

    def _uniform(self, *shape: int) -> torch.Tensor:
        """U(0, 1) samples of ``shape`` from :attr:`episode_generator`, on the env's device."""
        return torch.rand(*shape, generator=self.episode_generator, device="cpu").to(self.device)

    def _sample_target_angle(self, b: int) -> torch.Tensor:
        lo, hi = self.target_angle_range
        return lo + (hi - lo) * self._uniform(b)

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        # Contacts PhysX reports for these envs still describe the previous episode until the next substep.
        self._contacts_valid[env_idx] = False
        self._step_out = None
        with torch.device(self.device):
            b = len(env_idx)
            # Evaluation pins the reference (index into self.bank.references) and the target angle.
            if options.get("reference_index") is not None:
                self.ref_index[env_idx] = int(options["reference_index"])
            else:
                self.ref_index[env_idx] = self.bank.sample(self.env_object_index[env_idx].cpu(),
                                                           generator=self.episode_generator).to(self.device)
            if options.get("target_angle") is not None:
                self.target_angle[env_idx] = float(options["target_angle"])
            else:
                self.target_angle[env_idx] = self._sample_target_angle(b)
            self._noise_scale = 0.0 if options.get("noise") is False else 1.0
            self.init_angle[env_idx] = 0.0
            self.max_opening[env_idx] = 0.0
            base_pos, base_rot = self.rest_pos[env_idx], self.rest_rot[env_idx]
            self.obj.set_root_pose(Pose.create_from_pq(base_pos, matrix_to_quat(base_rot)))
            self.obj.set_qpos(torch.zeros(b, 1))
            self.obj.set_qvel(torch.zeros(b, 1))
            if not self.fix_base:
                self.obj.set_root_linear_velocity(torch.zeros(b, 3))
                self.obj.set_root_angular_velocity(torch.zeros(b, 3))
            self.base_pos_init[env_idx] = base_pos
            # At reset the part is closed (angle 0), so its frame is the base frame.
            part_pos, part_rot = base_pos, base_rot
            centre_w = base_pos + (base_rot @ self.object_centre_c[env_idx].unsqueeze(-1)).squeeze(-1)
            for side in self.sides:
                self._initialize_hand(side, env_idx, part_pos, part_rot, centre_w)

    def _initialize_hand(self, side, env_idx, part_pos, part_rot, centre_w):
        b, cfg, ref = len(env_idx), self.init_cfg, self.ref_index[env_idx]
        kin, bank = self.kin[side], self.bank
        active = bank.active[side][ref]
        goal = {
            "finger_q": bank.finger_q[side][ref],
            "wrist_pos_p": bank.wrist_pos_p[side][ref],
            "wrist_rot_p": bank.wrist_rot_p[side][ref],
            "contacts": bank.contacts[side][ref],
            "active": active,
        }
        q_goal = torch.cat((torch.zeros(b, 6), goal["finger_q"]), -1)
        kp_palm = kin.keypoints_palm(q_goal)
        goal["keypoints_p"] = goal["wrist_pos_p"][:, None, :] + kp_palm @ goal["wrist_rot_p"].transpose(-1, -2)
        for key, value in goal.items():
            self.goals.setdefault(side, {}).setdefault(key, torch.zeros((self.num_envs,) + value.shape[1:], dtype=value.dtype))
            self.goals[side][key][env_idx] = value

        wrist_w = part_pos + (part_rot @ goal["wrist_pos_p"].unsqueeze(-1)).squeeze(-1)
        wrist_rot_w = part_rot @ goal["wrist_rot_p"]
        away = wrist_w - centre_w
        away[:, 2] *= 0.5
        away = away / away.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        start = wrist_w + cfg["pregrasp_offset"] * away
        noise = self._noise_scale
        start[:, :2] += (2 * self._uniform(b, 2) - 1) * cfg["noise_xy"] * noise
        start[:, 2] += cfg["noise_z"] * noise
        parked = centre_w + torch.tensor([0.0, -1.0 if side == "right" else 1.0, 0.5]) * cfg["inactive_offset"]
        root_pos = torch.where(active[:, None], start, parked)
        root_rot = torch.where(active[:, None, None], wrist_rot_w, torch.eye(3).expand(b, 3, 3))
        q = torch.zeros(b, 51)
        q[:, 6:] = cfg["finger_scale"] * goal["finger_q"]
        q[:, 3:] += (2 * self._uniform(b, 48) - 1) * cfg["noise_joint"] * noise
        q = torch.where(active[:, None], kin.clip(q), torch.zeros_like(q))
        self.root_pos[side][env_idx], self.root_rot[side][env_idx] = root_pos, root_rot
        self.hold_q[side][env_idx] = q
        robot = self.hand_agents[side].robot
        robot.set_root_pose(Pose.create_from_pq(root_pos, matrix_to_quat(root_rot)))
        robot.set_qpos(q[:, self.to_sapien[side]])
        robot.set_qvel(torch.zeros(b, 51))
        self._set_drive_targets(side, q)

    # ------------------------------------------------------------------ actions
    def _set_drive_targets(self, side: str, targets: torch.Tensor) -> None:
        if self.gpu_sim_enabled:
            self.hand_agents[side].controller.set_drive_targets(targets)
        else:
            for joint, t in zip(self._cpu_joints[side], targets[0].tolist()):
                joint.set_drive_target(t)

    def _split_action(self, action) -> dict[str, torch.Tensor]:
        if isinstance(action, dict):
            return {s: torch.as_tensor(action[s], device=self.device, dtype=torch.float32).reshape(self.num_envs, 51) for s in self.sides}
        action = torch.as_tensor(action, device=self.device, dtype=torch.float32).reshape(self.num_envs, 51 * len(self.sides))
        return {s: action[:, 51 * i: 51 * (i + 1)] for i, s in enumerate(self.sides)}

    @property
    def sim_seconds(self) -> float:
        """Wall seconds inside PhysX so far: the benchmark's "raw simulation of the same trajectory"."""
        return self.stage_seconds["physics"]

    def _step_action(self, action):
        clock = self.stage_seconds
        if action is not None:
            out = self._step_outputs()
            t0 = time.perf_counter()
            targets = self.action_math(self._split_action(action), self._readout.q, out["part_pos_w"], out["part_rot_w"],
                                      self._episode_tensors())
            t1 = time.perf_counter()
            for side, t in targets.items():
                self._set_drive_targets(side, t)
            apply_drive_targets(self.scene)  # GPU: upload only the targets (src.envs.gpu)
            t2 = time.perf_counter()
            clock["action_math"] += t1 - t0
            clock["drive_targets"] += t2 - t1
        t0 = time.perf_counter()
        for _ in range(self._sim_steps_per_control):
            self.scene.step()
        if self.gpu_sim_enabled:
            self.scene._gpu_fetch_all()
        clock["physics"] += time.perf_counter() - t0
        self._contacts_valid[:] = True
        self._step_out = None
        return action

    # ------------------------------------------------------------------ state, success, reward
    def _episode_tensors(self) -> dict:
        return dict(goals=self.goals, root_pos=self.root_pos, root_rot=self.root_rot, target_angle=self.target_angle,
                    init_angle=self.init_angle, base_pos_init=self.base_pos_init, mass_top=self.mass_top,
                    mass_bottom=self.mass_bottom, hold_q=self.hold_q)

    def _step_outputs(self) -> dict:
        """State, features, reward terms and metrics of the current simulator state (computed once per step)."""
        if self._step_out is None:
            t0 = time.perf_counter()
            readout = self._cpu_reader.read() if self._cpu_reader is not None else read_sim_batched(self)
            readout.impulses = readout.impulses * self._contacts_valid[:, None, None, None]
            self._readout = readout
            t1 = time.perf_counter()
            self._step_out = self._step_fn(self._readout, self._episode_tensors())
            self.stage_seconds["read"] += t1 - t0
            self.stage_seconds["step_math"] += time.perf_counter() - t1
        return self._step_out

    @property
    def current_state(self) -> EnvState:
        """Hands and object now, as the features see them (computed on demand: the step itself doesn't need it)."""
        self._step_outputs()
        return state_from_readout(self._readout, self.kin, self.root_pos, self.root_rot, self.part_name,
                                  self.mass_top, self.mass_bottom)

    def evaluate(self) -> dict:
        self._step_out = None  # evaluate() is where ManiSkill starts a step's reads: always fresh
        out = self._step_outputs()
        self.max_opening = torch.maximum(self.max_opening, out["opening"])
        return dict(
            success=self._success(out),
            fail=out["nan"],
            angle=out["angle"],
            target_angle=self.target_angle.clone(),
            angle_error=(self.target_angle - out["angle"]).abs(),
            base_displacement=out["base_displacement"],
            max_opening=self.max_opening.clone(),
        )

    def _success(self, step: dict) -> torch.Tensor:
        """(N,) bool from the step outputs of :class:`StepMath` (``opening``, ``base_displacement``, ...)."""
        raise NotImplementedError

    def _get_obs_agent(self):
        return {}

    def _get_obs_extra(self, info: dict):
        return dict(self._step_outputs()["obs"])

    def compute_dense_reward(self, obs, action, info: dict):
        out = self._step_outputs()
        info["hand_reward"] = dict(out["hand_reward"])
        info["reward_terms"] = {side: dict(logs) for side, logs in out["reward_terms"].items()}
        return sum(info["hand_reward"].values())

    def compute_normalized_dense_reward(self, obs, action, info: dict):
        return self.compute_dense_reward(obs, action, info) / 10.0
