"""HandObjectEnv: one or two MANO-topology hands and one articulated object on a table.

The shared base of the grasp, articulate and dynamic tasks (ManiSkill ``BaseEnv``). A task is a thin
subclass: its ``task_name`` (its defaults: ``src.config.compose.task_defaults(name)``), its success test
(``_success``) and, where it has stages, ``_stage_plan`` and ``_on_enter_stage``. Everything else —
scene, references, episodes as per-env tensors (``src.envs.episodes``), residual actions, features and the reward
terms the task's config names — lives here or in ``src.mdp``. ``evaluate()`` feeds both the
reward and the success flag.

Observations (``obs_mode="state_dict"``): ``obs["extra"][side]`` is the (N, 276) feature vector of
each hand (``src.mdp.features``). Actions: a dict ``{side: (N, 51)}`` of residuals, or one
(N, 51·H) tensor in ``self.sides`` order. ``info["hand_reward"][side]`` is each hand's reward, which
is what the per-hand learners train on; the env's scalar reward is their sum.

The env is built from its config (:class:`src.config.schema.EnvConfig`, ``self.cfg``): the task's
schema defaults, then ``cfg=`` (a run config or part of one), then keywords naming single options
(``residual_base="reference"``; :mod:`src.config.env`). ``hands`` and ``fix_base`` are the env's
own: which hands it simulates and whether the object base is fixed (the curriculum phase's).
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from collections.abc import Sequence

import sapien
import torch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.utils.structs.pose import Pose
from mani_skill.utils.structs.types import DefaultMaterialsConfig, SceneConfig, SimConfig

from src.assets.hand import (
    TIP_KEYPOINT_INDICES,
    canonical_to_sapien_index,
    check_side,
    contact_link_names,
    open_hand_geometry,
    sapien_to_canonical_index,
)
from src.assets.registry import object_asset
from src.config.env import env_config
from src.envs.agents import OPEN_HAND_URDF, HandGains, make_hand_agent
from src.envs.cameras import CameraMixin, render_backend_for
from src.envs.compiled import CompiledOrEager
from src.envs.contract import GymContract
from src.envs.episodes import EpisodeTensors, approach_pose, pose_from_vector, target_base_pose
from src.envs.gpu import apply_drive_targets, clear_sim_state, gpu_memory_config
from src.envs.physx_gpu import prepare_gpu_backend
from src.envs.references import ReferenceBank, default_reference_dir
from src.envs.scene import (
    CpuContactReader,
    GpuContactReader,
    build_table,
    closed_centre,
    filter_hand_collisions,
    load_objects,
    set_hinge_stop,
)
from src.envs.stages import Stage
from src.envs.state import CpuSimReader, EnvState, SimReadout, read_sim_batched
from src.envs.step_math import (
    CONTROL_POLICY,
    CONTROL_SYNTHESIS,
    ActionMath,
    PackedStepMath,
    StepMath,
    episode_state,
)
from src.mdp.control import ActionScales, cap_push, driven_action_mask
from src.mdp.kinematics import HandKinematics
from src.mdp.rotations import mat_vec, matrix_to_quat, quat_to_matrix
from src.mdp.terms import RewardTerms

#: The CPU drive targets are one SAPIEN call per joint (51 a hand): mapped, they run with no loop body.
_set_drive_target = sapien.physx.PhysxArticulationJoint.set_drive_target

#: Stages of a control step timed in ``HandObjectEnv.stage_seconds``.
STAGES = ("read", "step_math", "action_math", "drive_targets", "physics")


class HandObjectEnv(CameraMixin, GymContract, BaseEnv):
    SUPPORTED_OBS_MODES = ("state_dict", "state", "none")
    SUPPORTED_REWARD_MODES = ("dense", "normalized_dense", "sparse", "none")
    task_name = "articulate"  # its defaults: its schema, src.config.schema.TASKS[task_name] (or conf/task/<name>.yaml)
    #: info keys the trainer averages over finished episodes (``episode/<key>`` in the logs).
    episode_metrics: tuple[str, ...] = ("success", "base_displacement")

    def __init__(self, *args, hands: Sequence[str] = ("right",), fix_base: bool = True, cfg=None, **kwargs):
        self.cfg = cfg = env_config(self.task_name, cfg, kwargs)  # takes the config keywords out of kwargs
        kwargs.setdefault("num_envs", cfg.sim.num_envs)
        kwargs.setdefault("sim_backend", cfg.sim.backend)
        # GPU PhysX's library and driver first: without them, one line now rather than a hang or a
        # traceback deep inside SAPIEN once the scene is being built (src.envs.physx_gpu).
        prepare_gpu_backend(kwargs["sim_backend"], kwargs["num_envs"])
        self.sides = tuple(check_side(s) for s in hands)
        if len(set(self.sides)) != len(self.sides) or not self.sides:
            raise ValueError(
                f"hands must be a non-empty list of distinct sides from ('right', 'left'), got {list(hands)}"
            )
        self.fix_base = bool(fix_base)
        self.object_names = list(cfg.objects.names)
        self.object_source = cfg.objects.source
        self.assets = {name: object_asset(name, self.object_source) for name in dict.fromkeys(self.object_names)}
        self.reference_dir = str(cfg.objects.reference_dir or default_reference_dir(self.object_source))
        hand = cfg.hand
        self.hand_urdfs = {s: hand.urdf.format(side=s) if hand.urdf else str(OPEN_HAND_URDF[s]) for s in self.sides}
        # A hand other than the open one (e.g. the MANO hand built by `python -m src.prepare`) ships
        # its FK geometry as JSON beside its URDF; the open hand's is computed from hand_length.
        self.hand_geometry_files = {s: hand.geometry.format(side=s) for s in self.sides} if hand.geometry else {}
        self.gains = HandGains(**dataclasses.asdict(hand.gains))
        self.action_scales = ActionScales(**dataclasses.asdict(hand.action_scales))
        self.residual_base = cfg.method.residual_base or hand.residual_base  # a method's (pd_ik) wins
        self.reward_terms = RewardTerms(
            {t: w for t, w in cfg.task.reward_weights.items() if w is not None},
            clip=cfg.reward.clip,
            where="task.reward_weights",
        )
        self.stages = self._stage_plan()
        if len(self.sides) > 1:  # how often a shared env's episode is bi-manual (phase 2)
            self.episode_metrics = (*type(self).episode_metrics, "both_hands")
        # Wall seconds per stage of a control step, summed over the env's life (the benchmark's
        # breakdown; "physics" is its raw-simulation time). CPU wall time: on GPU, kernels are
        # asynchronous, so a stage shows its launch cost unless something syncs inside it.
        self.stage_seconds = dict.fromkeys(STAGES, 0.0)
        # CPU generator of every episode draw (see reset): the same stream on the CPU and GPU backends.
        self.episode_generator = torch.Generator().manual_seed(0)
        self.bank = ReferenceBank(
            self.object_names,
            self.reference_dir,
            cfg.task.reference_kinds,
            self.sides,
            split=cfg.objects.reference_split,
        )
        agent_classes = tuple(make_hand_agent(s, self.hand_urdfs[s], self.gains) for s in self.sides)
        # More objects than sub-scenes (a CPU env holds one): rebuild the scene at every reset,
        # cycling through the objects, so every object is trained on.
        self._scene_builds = 0
        if len(self.object_names) > int(kwargs["num_envs"]):
            kwargs.setdefault("reconfiguration_freq", 1)
        kwargs.setdefault("obs_mode", "state_dict")
        kwargs.setdefault("reward_mode", "dense")
        # No render device unless a render mode asks for one: training needs no Vulkan.
        kwargs.setdefault("render_backend", render_backend_for(kwargs.get("render_mode"), kwargs.get("sim_backend")))
        super().__init__(*args, robot_uids=agent_classes, **kwargs)
        self._configure_action_space()  # residuals, keyed by side (src.envs.contract)

    # ------------------------------------------------------------------ configuration
    @property
    def _default_sim_config(self):
        return SimConfig(
            sim_freq=100 * self.cfg.sim.substeps,
            control_freq=100,
            spacing=3,
            scene_config=SceneConfig(solver_position_iterations=self.cfg.sim.solver_position_iterations),
            default_materials_config=DefaultMaterialsConfig(
                static_friction=self.cfg.objects.friction, dynamic_friction=self.cfg.objects.friction
            ),
            gpu_memory_config=gpu_memory_config(dataclasses.asdict(self.cfg.sim.gpu_memory)),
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
        chosen = options.get("object")  # reset(options={"object": name, "reconfigure": True}) picks it
        if chosen is not None and chosen not in self.object_names:
            raise ValueError(f"reset option object={chosen!r} is not one of this env's objects {self.object_names}")
        k = self._scene_builds * self.num_envs
        self.env_object_names = (
            [chosen] * self.num_envs
            if chosen is not None
            else [self.object_names[(k + i) % len(self.object_names)] for i in range(self.num_envs)]
        )
        self._scene_builds += 1
        self.obj = load_objects(self.scene, [self.assets[n] for n in self.env_object_names], self.fix_base)
        for joint in self.obj.get_active_joints():
            # SAPIEN ignores URDF joint friction and would leave PhysX's default 0.05 on the hinge.
            joint.set_friction(0.0)
            if self.cfg.objects.hinge_stop is not None:
                set_hinge_stop(joint, self.cfg.objects.hinge_stop)
        for side, agent in self.hand_agents.items():
            filter_hand_collisions(agent.robot, side)

    def _after_reconfigure(self, options: dict):
        dev = self.device
        self.bank.to(dev)
        self.env_object_index = torch.tensor([self.bank.object_index(n) for n in self.env_object_names], device=dev)
        asset_list = [self.assets[n] for n in self.env_object_names]
        n = self.num_envs
        self.episode = EpisodeTensors(
            self.sides, n, dev, [a.mass_top for a in asset_list], [a.mass_bottom for a in asset_list]
        )
        self.rest_pos = torch.tensor([[0.0, 0.0, a.rest_z] for a in asset_list], device=dev)
        self.rest_rot = quat_to_matrix(
            torch.tensor([a.rest_quat_wxyz for a in asset_list], dtype=torch.float32, device=dev)
        )
        self.object_centre_c = torch.tensor([closed_centre(a) for a in asset_list], dtype=torch.float32, device=dev)
        self.angle_limits = torch.tensor([a.limits for a in asset_list], dtype=torch.float32, device=dev)
        self._retarget = torch.zeros(n, dtype=torch.bool, device=dev)  # envs whose target the env draws anew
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
        self._cpu_contacts_stale = True
        if getattr(self, "_step_passes_device", None) != dev:
            self._build_step_passes()
        elif self.episode.layout != self._packed_step.layout:  # fixed by sides and num_envs, so never
            raise RuntimeError("the new episode tensors are laid out unlike those the step math was built for")
        self._step_out: dict | None = None
        self._readout_flat: torch.Tensor | None = None
        self._readout_views: SimReadout | None = None

    def _build_step_passes(self) -> None:
        """The per-step math (:class:`StepMath`, :class:`ActionMath`), built once per device: nothing
        in it depends on the object, so a reconfigure (a new object) keeps it, compiled or not."""
        cfg, dev = self.cfg, self.device
        self._step_passes_device = dev
        groups = cfg.hand.action_groups
        self._driven_mask = None if groups is None else driven_action_mask(groups, dev)  # hand.action_groups
        self.kin = {s: HandKinematics(self._hand_geometry(s), dev) for s in self.sides}
        keypoint_scale = torch.ones(21, device=dev)
        keypoint_scale[list(TIP_KEYPOINT_INDICES)] = cfg.reward.tip_ratio
        self.keypoint_scale = keypoint_scale
        gains, stiff = self.gains, cfg.hand.synthesis_gains
        ratio = torch.tensor(
            [stiff.wrist_translation_p / gains.wrist_translation_p] * 3
            + [stiff.wrist_rotation_p / gains.wrist_rotation_p] * 3,
            device=dev,
        )
        synthesis = cfg.task.synthesis
        self.action_math = ActionMath(
            self.sides,
            self.kin,
            self.action_scales,
            self.residual_base,
            (synthesis.position_rate, synthesis.rotation_rate)
            if any(st.control == CONTROL_SYNTHESIS for st in self.stages)
            else None,
            ratio,
            cfg.method.wrist_angle_lead,
            None if synthesis.schedule == "ramp" else max(1, round(synthesis.duration * self.control_freq)),
            cfg.hand.wrist_action_frame,
        )
        self.step_math = StepMath(
            self.sides,
            self.kin,
            self.reward_terms,
            self.fix_base,
            cfg.method.features.articulation,
            cfg.reward.impulse_cap_per_kg,
            self.keypoint_scale,
            joint_limit_margin=cfg.faults.joint_limit_margin,
            workspace_radius=cfg.faults.workspace_radius,
            progress_width=cfg.reward.progress_width,
            action_math=self.action_math,
        )
        # Called on the readout's flat form and the episode's buffers: a few inputs rather than ~40.
        self._packed_step = PackedStepMath(self.step_math, self.episode, self._success)
        # sim.compile: one fused kernel where a compiler is found, else eager (src.envs.compiled).
        # It includes the action math's preparation; what waits for the actions is a few ops.
        self._step_fn = (
            CompiledOrEager(self._packed_step, self.gpu_sim_enabled, after=cfg.sim.compile_after_steps)
            if cfg.sim.compile
            else self._packed_step
        )

    def _hand_geometry(self, side: str):
        path = self.hand_geometry_files.get(side)
        if path is None:
            return open_hand_geometry(side, self.cfg.hand.hand_length)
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
        out = super().reset(seed=seed, options=options)
        self.episode.check_packed()  # a tensor replaced since the last reset would be invisible to the step math
        return out

    def _uniform(self, *shape: int) -> torch.Tensor:
        """U(0, 1) samples of ``shape`` from :attr:`episode_generator`, on the env's device."""
        return torch.rand(*shape, generator=self.episode_generator, device="cpu").to(self.device)

    def _option(self, options: dict, key: str, b: int, width: int | None = None) -> torch.Tensor | None:
        """A reset option for ``b`` envs: a scalar/row for all of them, or one per env; None if absent."""
        value = options.get(key)
        if value is None:
            return None
        value = torch.as_tensor(value, dtype=torch.float32, device=self.device)
        if width is None:
            return value.reshape(-1).expand(b) if value.numel() == 1 else value.reshape(b)
        return value.reshape(-1, width).expand(b, width)

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        # Contacts PhysX reports for these envs still describe the previous episode until the next substep.
        self._contacts_valid[env_idx] = False
        self._cpu_contacts_stale = True
        self._step_out = None
        ep = self.episode
        with torch.device(self.device):
            b = len(env_idx)
            # Evaluation pins the reference (index into self.bank.references) and the targets.
            ref = self._option(options, "reference_index", b)
            if ref is None:
                ref = self.bank.sample(self.env_object_index[env_idx], generator=self.episode_generator)
            ref = ref.long().to(self.device)
            ep.assign_reference(env_idx, self.bank, ref, self.kin)
            angle = self._option(options, "target_angle", b)
            # Pinned targets (evaluation) stay; drawn ones are drawn again every retarget_steps.
            self._retarget[env_idx] = angle is None
            if angle is None:
                angle = self._draw_target_angle(ref)
            ep.set_targets(env_idx, target_angle=angle)
            self._noise_scale = 0.0 if options.get("noise") is False else 1.0
            ep.init_angle[env_idx] = 0.0
            ep.max_opening[env_idx] = 0.0
            ep.max_lift[env_idx] = 0.0
            base_pos, base_rot = self.rest_pos[env_idx], self.rest_rot[env_idx]
            self.obj.set_root_pose(Pose.create_from_pq(base_pos, matrix_to_quat(base_rot)))
            self.obj.set_qpos(torch.zeros(b, 1))
            self.obj.set_qvel(torch.zeros(b, 1))
            if not self.fix_base:
                self.obj.set_root_linear_velocity(torch.zeros(b, 3))
                self.obj.set_root_angular_velocity(torch.zeros(b, 3))
            ep.set_base_start(env_idx, base_pos, base_rot)
            target_pos, target_rot = self._target_base_pose(options, base_pos, base_rot)
            ep.set_targets(env_idx, target_base_pos=target_pos, target_base_rot=target_rot)
            ep.set_stage(env_idx, 0, self.stages[0].control)
            centre_w = base_pos + mat_vec(base_rot, self.object_centre_c[env_idx])
            for side in self.sides:
                # At reset the part is closed (angle 0), so every part's frame is the base frame.
                self._initialize_hand(side, env_idx, base_pos, base_rot, centre_w)

    def _draw_target_angle(self, ref: torch.Tensor) -> torch.Tensor:
        """ω̄ per env of references ``ref`` (b,): a grasp keeps the part closed (0); articulation
        targets ~ U(task.target_angle_range)."""
        lo, hi = self.cfg.task.target_angle_range
        return torch.where(self.bank.is_grasp[ref], 0.0, lo + (hi - lo) * self._uniform(len(ref)))

    def _target_base_pose(self, options: dict, base_pos: torch.Tensor, base_rot: torch.Tensor):
        b = len(base_pos)
        pose = self._option(options, "target_base_pose", b, 7)
        if pose is not None:
            return pose_from_vector(pose)
        offset = self._option(options, "target_base_offset", b, 6)
        if offset is None:
            target = self.cfg.task.target_base
            (xlo, xhi), (ylo, yhi), (zlo, zhi) = target.position_range
            lo = torch.tensor([xlo, ylo, zlo], device=self.device)
            hi = torch.tensor([xhi, yhi, zhi], device=self.device)
            noise = target.rotation_noise
            offset = torch.cat((lo + (hi - lo) * self._uniform(b, 3), noise * (2 * self._uniform(b, 3) - 1)), -1)
        return target_base_pose(base_pos, base_rot, offset)

    def _initialize_hand(self, side, env_idx, part_pos, part_rot, centre_w):
        b, cfg, goal = len(env_idx), self.cfg.task.init, self.episode.goals[side]
        kin, active = self.kin[side], goal["active"][env_idx]
        wrist_w = part_pos + mat_vec(part_rot, goal["wrist_pos_p"][env_idx])
        wrist_rot_w = part_rot @ goal["wrist_rot_p"][env_idx]
        start = approach_pose(wrist_w, centre_w, cfg.pregrasp_offset)
        noise = self._noise_scale
        start[:, :2] += (2 * self._uniform(b, 2) - 1) * cfg.noise_xy * noise
        start[:, 2] += cfg.noise_z * noise
        parked = centre_w + torch.tensor([0.0, -1.0 if side == "right" else 1.0, 0.5]) * cfg.inactive_offset
        root_pos = torch.where(active[:, None], start, parked)
        root_rot = torch.where(active[:, None, None], wrist_rot_w, torch.eye(3).expand(b, 3, 3))
        q = torch.zeros(b, 51)
        q[:, 6:] = cfg.finger_scale * goal["finger_q"][env_idx]
        q[:, 3:] += (2 * self._uniform(b, 48) - 1) * cfg.noise_joint * noise
        q = torch.where(active[:, None], kin.clip(q), torch.zeros_like(q))
        self.episode.root_pos[side][env_idx], self.episode.root_rot[side][env_idx] = root_pos, root_rot
        self.episode.hold_q[side][env_idx] = q
        self.episode.wrist_push[side][env_idx] = 0.0
        robot = self.hand_agents[side].robot
        robot.set_root_pose(Pose.create_from_pq(root_pos, matrix_to_quat(root_rot)))
        robot.set_qpos(q[:, self.to_sapien[side]])
        robot.set_qvel(torch.zeros(b, 51))
        self._set_drive_targets(side, q)

    def set_targets(self, env_idx: torch.Tensor | None = None, **targets: torch.Tensor) -> None:
        """Change the targets of envs ``env_idx`` (all: None) mid-episode: ``target_angle`` (b,),
        ``target_base_pos`` (b, 3), ``target_base_rot`` (b, 3, 3); the next observation sees them."""
        idx = (
            torch.arange(self.num_envs, device=self.device)
            if env_idx is None
            else torch.as_tensor(env_idx, device=self.device)
        )
        self.episode.set_targets(
            idx, **{k: torch.as_tensor(v, dtype=torch.float32, device=self.device) for k, v in targets.items()}
        )
        self._step_out = None

    # ------------------------------------------------------------------ stages
    def _stage_plan(self) -> tuple[Stage, ...]:
        """The task's stages in order (``src.envs.stages``); the last lasts to the end of the episode."""
        return (Stage(self.task_name, CONTROL_POLICY, 0),)

    def _on_enter_stage(self, env_idx: torch.Tensor, stage: int) -> None:
        """Rewrite the goals of envs ``env_idx`` (b,) entering ``self.stages[stage]`` (task hook)."""

    def _update_scripted_targets(self) -> None:
        """Write ``episode.scripted_q`` for envs in scripted stages (task hook; called every step)."""

    def _advance_stages(self) -> None:
        """After a control step: envs whose stage has run its steps enter the next one."""
        ep = self.episode
        for i in range(len(self.stages) - 1):
            ending = torch.nonzero((ep.stage == i) & (ep.stage_steps >= self.stages[i].steps)).flatten()
            if len(ending):
                if self.stages[i + 1].control == CONTROL_SYNTHESIS:  # where the profile schedule starts from
                    out = self._step_outputs()
                    ep.synthesis_start_pos[ending] = out["base_pos_w"][ending]
                    ep.synthesis_start_rot[ending] = out["base_rot_w"][ending]
                    for side in self.sides:
                        ep.synthesis_wrist_pos[side][ending] = out["wrist_pos_w"][side][ending]
                        ep.synthesis_wrist_rot[side][ending] = out["wrist_rot_w"][side][ending]
                ep.set_stage(ending, i + 1, self.stages[i + 1].control)
                self._on_enter_stage(ending, i + 1)
        if self.cfg.task.retarget_steps is not None:
            # Several targets per episode (task.retarget_steps): each update sees more of them.
            due = self._retarget & (ep.stage_steps > 0) & (ep.stage_steps % self.cfg.task.retarget_steps == 0)
            idx = torch.nonzero(due).flatten()
            if len(idx):
                ep.set_targets(idx, target_angle=self._draw_target_angle(ep.reference_index[idx]))
        self._update_scripted_targets()

    # ------------------------------------------------------------------ actions
    def _set_drive_targets(self, side: str, targets: torch.Tensor) -> None:
        if self.gpu_sim_enabled:
            self.hand_agents[side].controller.set_drive_targets(targets)
        else:
            deque(map(_set_drive_target, self._cpu_joints[side], targets[0].tolist()), maxlen=0)

    def _split_action(self, action) -> dict[str, torch.Tensor]:
        if isinstance(action, dict):
            return {s: self._hand_action(action[s]) for s in self.sides}
        action = torch.as_tensor(action, device=self.device, dtype=torch.float32).reshape(
            self.num_envs, 51 * len(self.sides)
        )
        return {s: action[:, 51 * i : 51 * (i + 1)] for i, s in enumerate(self.sides)}

    def _hand_action(self, action) -> torch.Tensor:
        """One hand's residuals as an (N, 51) float32 tensor on the env's device."""
        if (
            type(action) is torch.Tensor  # the trainer's case, as it is: no conversion op
            and action.dtype == torch.float32
            and action.shape == (self.num_envs, 51)
            and action.device == self.device
        ):
            return action
        return torch.as_tensor(action, device=self.device, dtype=torch.float32).reshape(self.num_envs, 51)

    def _integrate_wrist_push(self, actions: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``hand.wrist_action_mode=integrated``: each wrist-translation action adds ``rate`` × itself to
        a push held over the episode (capped at ``limit`` action units, if set), which then acts as the
        absolute push would. White exploration noise on a held push random-walks, as the paper's
        residuals on the current joints do, instead of averaging out on an integrating lid."""
        mode = self.cfg.hand.wrist_action_mode
        out = {}
        for side, a in actions.items():
            push = cap_push(self.episode.wrist_push[side] + mode.rate * a[:, :3], mode.limit, mode.cap)
            self.episode.wrist_push[side].copy_(push)
            out[side] = torch.cat((push, a[:, 3:]), -1)
        return out

    @property
    def sim_seconds(self) -> float:
        """Wall seconds inside PhysX so far: the benchmark's "raw simulation of the same trajectory"."""
        return self.stage_seconds["physics"]

    def _step_action(self, action):
        clock = self.stage_seconds
        if action is not None:
            out = self._step_outputs()
            t0 = time.perf_counter()
            actions = self._split_action(action)
            if self._driven_mask is not None:
                actions = {s: torch.where(self._driven_mask, a, 0.0) for s, a in actions.items()}
            mode = self.cfg.hand.wrist_action_mode
            if mode.mode == "integrated":
                actions = self._integrate_wrist_push(actions)
            elif mode.limit is not None:
                actions = {
                    s: torch.cat((cap_push(a[:, :3], mode.limit, mode.cap), a[:, 3:]), -1) for s, a in actions.items()
                }
            targets = self.action_math.apply(actions, out["action_prep"])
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
        if self.gpu_sim_enabled:
            self._contacts_valid[:] = True
        else:  # one env: a Python flag, no tensor op per step
            self._cpu_contacts_stale = False
        self.episode.stage_steps.add_(1)
        self._step_out = None
        return action

    # ------------------------------------------------------------------ state, success, reward
    def _step_outputs(self) -> dict:
        """State, features, reward terms and metrics of the current simulator state (computed once per step)."""
        if self._step_out is None:
            t0 = time.perf_counter()
            if self._cpu_reader is not None:
                flat = self._cpu_reader.read(contacts=not self._cpu_contacts_stale)
            else:
                flat = read_sim_batched(self)
            self._readout_flat, self._readout_views = flat, None
            t1 = time.perf_counter()
            self._step_out = self._step_fn(flat, *self.episode.buffers)
            self.stage_seconds["read"] += t1 - t0
            self.stage_seconds["step_math"] += time.perf_counter() - t1
        return self._step_out

    @property
    def _readout(self) -> SimReadout:
        """This step's readout, field by field (views of its flat form)."""
        self._step_outputs()
        if self._readout_views is None:
            self._readout_views = SimReadout.unflatten(self._readout_flat, self.sides)
        return self._readout_views

    @property
    def current_state(self) -> EnvState:
        """Hands and object now, as the features see them (computed on demand: the step itself doesn't need it)."""
        self._step_outputs()
        return episode_state(self._readout, self.kin, self.episode.as_dict())

    def evaluate(self) -> dict:
        # evaluate() is where ManiSkill starts a step's reads: always fresh. Stages advance first
        # (their hooks may read the state and rewrite goals), so what follows sees the new goals.
        self._step_out = None
        self._advance_stages()
        self._step_out = None
        out = self._step_outputs()
        self.episode.max_opening.copy_(out["max_opening"])
        self.episode.max_lift.copy_(out["max_lift"])
        info = out["info"]
        return dict(
            success=out["success"],
            fail=info["fail"],
            exploded=out["exploded"],
            angle=out["angle"],
            target_angle=info["target_angle"],
            angle_error=info["angle_error"],
            max_opening=out["max_opening"],
            base_pos=out["base_pos_w"],
            base_quat=out["base_quat_w"],
            base_pos_init=info["base_pos_init"],
            base_quat_init=info["base_quat_init"],
            target_base_pos=info["target_base_pos"],
            target_base_quat=info["target_base_quat"],
            base_displacement=out["base_displacement"],
            lift_height=out["lift_height"],
            max_lift=out["max_lift"],
            position_error=out["position_error"],
            orientation_error=out["orientation_error"],
            stage=info["stage"],
            both_hands=info["both_hands"],
            hand_qpos=out["q"],
        )

    def _success(self, step: dict, episode: dict) -> torch.Tensor:
        """(N,) bool from the step outputs of :class:`StepMath` (``opening``, ``lift_height``, ...)
        and the episode's tensors (:meth:`EpisodeTensors.as_dict`).

        It runs inside the step math (compiled with it): a pure function of these two and of
        constants (the config, the reference bank), reading no other env state."""
        raise NotImplementedError

    def _get_obs_agent(self):
        # Named parts of obs_mode="state_dict" (ManiSkill flattens them for "state"): each hand's
        # joints in canonical MANO order, then (extra) each hand's features Φ and the episode's targets.
        out = self._step_outputs()
        return {s: {"qpos": out["q"][s], "qvel": out["qd"][s]} for s in self.sides}

    def _get_obs_extra(self, info: dict):
        out = self._step_outputs()  # the episode's targets: target_angle, target_base_pos / _quat, stage
        return {**out["obs"], "targets": out["obs_targets"]}

    def compute_dense_reward(self, obs, action, info: dict):
        out = self._step_outputs()
        info["hand_reward"] = dict(out["hand_reward"])
        info["reward_terms"] = {side: dict(logs) for side, logs in out["reward_terms"].items()}
        return out["reward"]

    def compute_normalized_dense_reward(self, obs, action, info: dict):
        return self.compute_dense_reward(obs, action, info) / 10.0
