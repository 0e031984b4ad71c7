"""The typed config: every option, its type, its default and what it accepts, written once.

Each dataclass is the schema of a config group or section (``src.config.store`` registers them in
Hydra's ConfigStore); a file in ``conf/<group>/`` starts from its group's schema and holds only
what differs from it. The env is built from these objects as they are (:class:`EnvConfig`), and
``gym.make`` without Hydra gets the same defaults. A field's trailing comment is its documentation
(the configuration reference prints it); ``opt(...)`` declares the values it accepts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

from src.config.checks import opt

SIDES = ("right", "left")
REFERENCE_KINDS = ("grasp", "articulate")
#: what src.bench can time (bench.measure)
BENCH_MEASURES = ("env", "physx", "inference", "train")
#: the keys of a benchmark row that say which run it is (src.bench's per-measure JSON lines, scripts/gpu_report.py)
BENCH_IDENTITY = (
    "task",
    "object",
    "hands",
    "fix_base",
    "backend",
    "compile",
    "num_envs",
    "workers",
    "device",
    "learner_device",
)


# --- task ------------------------------------------------------------------------------------------
@dataclass
class InitPose:
    """Where a hand starts an episode (SPEC §8)."""

    pregrasp_offset: float = opt(0.10, at_least=0)  # m, along object centre -> wrist (z halved)
    finger_scale: float = opt(0.3, at_least=0)  # initial fingers = finger_scale x reference
    noise_xy: float = opt(0.02, at_least=0)  # m, phase-1 noise of the wrist in x and y
    noise_z: float = 0.01  # m, a fixed offset up, as in the official code
    noise_joint: float = opt(0.05, at_least=0)  # rad, wrist rotation + fingers
    inactive_offset: float = 0.30  # m: where hands a reference does not use are parked


@dataclass
class TargetBase:
    """The episode's target 6-DoF base pose relative to its initial pose (default: stay put)."""

    position_range: list[list[float]] = opt(
        [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]], length=3
    )  # m, x, y, z offsets ~ U(lo, hi)
    rotation_noise: float = opt(0.0, at_least=0)  # rad per axis ~ U(-r, r)


@dataclass
class Synthesis:
    """Motion synthesis: how the wrists carry a held object to its target pose."""

    # profile: a minimum-jerk path of the base from where the stage found it to the target in
    # `duration` s, wrists carried at their start offset (ours) | ramp: min(1, rate x k) of the
    # remaining error per step (official), which tosses the object out of the hand near the target
    # (docs/differences.md)
    schedule: str = opt("profile", choices=("profile", "ramp"))
    duration: float = opt(1.5, above=0)  # s, the profile's path
    position_rate: float = opt(0.001, at_least=0)  # ramp only
    rotation_rate: float = opt(0.0005, at_least=0)  # ramp only


@dataclass
class SuccessThresholds:
    """Success tests (SPEC §10); each task reads its own."""

    open_threshold: float = 0.3  # rad opened (Suc.A) ...
    slip_distance: float = 0.4  # ... while the base moved less than this (m): the official "no slip" check
    lift_height: float = 0.1  # m above its start (Suc.G)
    position_error: float = 0.05  # composed sequence (Suc.T): final PE < position_error m,
    orientation_error: float = 0.2  # AE < orientation_error rad,
    angle_error: float = 0.5  # AAE < angle_error rad


@dataclass
class RelocationTarget:
    """The composed sequence's relocation target (SPEC §10 dynamic protocol)."""

    position_range: list[list[float]] = opt(
        [[-0.1, -0.05], [-0.1, -0.05], [0.0, 0.0]], length=3
    )  # m, x, y, z ~ U(lo, hi)
    yaw_range: float = opt(0.4, at_least=0)  # rad, yaw about the world z axis ~ U(-r, r)


@dataclass
class ComposedSequence:
    """The dynamic task's composed sequence (the official compose_eval's lengths, reference/artigrasp_dgrasp.md §9)."""

    compose: bool = False  # false: training (one reference per episode); true: the composed sequence
    grasp_steps: int = opt(260, at_least=1)
    lift_steps: int = opt(150, at_least=1)  # synthesis toward the initial pose raised by lift_height
    lift_height: float = 0.15
    relocate_steps: int = opt(300, at_least=1)  # synthesis toward the target base pose (back on the table)
    release_steps: int = opt(
        60, at_least=1
    )  # fingers open, wrist retreats release_distance along object centre -> wrist
    release_distance: float = 0.10
    transit_steps: int = opt(
        100, at_least=1
    )  # scripted wrist path to the articulation pre-grasp, arcing transit_lift up
    transit_lift: float = 0.15
    articulate_steps: int = opt(400, at_least=1)
    target_base: RelocationTarget = field(default_factory=RelocationTarget)
    target_angle_range: list[float] = opt([0.5, 0.6], length=2)  # rad, ω̄ of the articulation stage


#: r = r_im + r_task (paper eq. 2-8, Table III): term (src/mdp/rewards.py) -> positive weight of its
#: signed value. Every task's ``reward_weights`` starts from this map: a term every task uses is one
#: line here; a term one task uses, one line of its conf/task/<task>.yaml (``reward_weights:``).
PAPER_REWARD_WEIGHTS = {
    "keypoint_position": 3.0,  # x reward.tip_ratio on fingertips -> 12.0
    "pose_error": 0.2,
    "contact_fraction": 1.5,
    "contact_impulse": 1.5,
    "wrist_velocity": 0.5,
    "object_velocity": 0.2,
    "angle_error": 1.5,
    "angle_progress": 0.0,  # tanh((ω̄ − ω) / 0.1) · ω̇: not in the paper
    "angle_precision": 0.0,  # exp(−(ω̄ − ω)² / 0.1²): not in the paper; experiment=learn_track turns it on
    "base_displacement": 0.2,  # only while the base is free
}


@dataclass
class TaskConfig:
    """What every task has; a task's own schema below sets its values."""

    name: str = MISSING  # the task: articulate | grasp | dynamic
    env_id: str = MISSING  # the gym id of its env
    hands: list[str] = opt(
        ["right", "left"], non_empty=True, each_of=SIDES
    )  # phase 1 trains each in its own env; phase 2 both in one
    reference_kinds: list[str] = opt(
        MISSING, non_empty=True, each_of=REFERENCE_KINDS
    )  # which references of objects.reference_dir the episodes draw
    episode_length: int = opt(300, at_least=1)  # control steps (100 Hz)
    terminate_on_success: bool = (
        False  # gym.make's `terminated`: fail only (true: success too); training ignores success
    )
    reward_weights: dict[str, float | None] = opt(
        PAPER_REWARD_WEIGHTS
    )  # term (src/mdp/rewards.py) -> weight; null or 0: off
    target_angle_range: list[float] = opt(
        MISSING, length=2
    )  # rad, target angle ω̄ ~ U(lo, hi) per episode of an articulation reference
    target_base: TargetBase = field(default_factory=TargetBase)
    retarget_steps: int | None = opt(
        None, at_least=1
    )  # draw a new target every this many steps (null: one per episode; pinned targets stay)
    synthesis: Synthesis = field(default_factory=Synthesis)
    success: SuccessThresholds = field(default_factory=SuccessThresholds)
    init: InitPose = field(default_factory=InitPose)
    grasp_steps: int | None = opt(
        None, at_least=1
    )  # control steps of a grasp stage before motion synthesis (grasp task; null: none)
    sequence: ComposedSequence | None = None  # the composed sequence (dynamic task; null: none)


@dataclass
class ArticulateTask(TaskConfig):
    """Open the articulated part to a target angle without moving the base (SPEC §1, §8)."""

    name: str = "articulate"
    env_id: str = "ArtiGrasp-Articulate-v1"
    reference_kinds: list[str] = opt(["articulate"], non_empty=True, each_of=REFERENCE_KINDS)
    target_angle_range: list[float] = opt([0.5, 1.5], length=2)


@dataclass
class GraspTask(TaskConfig):
    """Grasp the object, lift it and carry it to a target 6-DoF pose (SPEC §1, §10): a grasp stage
    of grasp_steps (the policy moves wrist and fingers), then motion synthesis to episode_length."""

    name: str = "grasp"
    env_id: str = "ArtiGrasp-Grasp-v1"
    reference_kinds: list[str] = opt(["grasp"], non_empty=True, each_of=REFERENCE_KINDS)
    grasp_steps: int | None = opt(
        300, at_least=1
    )  # control steps of the grasp stage; training, as in the paper, is this stage only
    target_angle_range: list[float] = opt([0.0, 0.0], length=2)  # keep the part closed
    target_base: TargetBase = field(
        default_factory=lambda: TargetBase(  # SPEC §10 grasp protocol
            position_range=[[-0.15, 0.15], [-0.15, 0.15], [0.15, 0.45]], rotation_noise=0.3
        )
    )


@dataclass
class DynamicTask(TaskConfig):
    """Dynamic object grasping and articulation (SPEC §1): training mixes grasp and articulation
    references, one per episode; evaluation and generation run the composed sequence."""

    name: str = "dynamic"
    env_id: str = "ArtiGrasp-Dynamic-v1"
    reference_kinds: list[str] = opt(["grasp", "articulate"], non_empty=True, each_of=REFERENCE_KINDS)
    target_angle_range: list[float] = opt(
        [0.5, 1.5], length=2
    )  # articulation references in training; grasp references keep 0
    sequence: ComposedSequence | None = field(default_factory=ComposedSequence)


#: task name -> its schema (conf/task/<name>.yaml starts from it; the env of that name defaults to it)
TASKS: dict[str, type[TaskConfig]] = {"articulate": ArticulateTask, "grasp": GraspTask, "dynamic": DynamicTask}


# --- hand, objects, method, reward, sim ----------------------------------------------------------
@dataclass
class PDGains:
    """PD gains per joint group (SAPIEN drives; ManiSkill turns off gravity on hand links)."""

    wrist_translation_p: float = opt(400.0, above=0)  # N/m
    wrist_translation_d: float = opt(20.0, at_least=0)  # N s/m
    wrist_rotation_p: float = opt(50.0, above=0)  # N m/rad
    wrist_rotation_d: float = opt(0.5, at_least=0)
    finger_p: float = opt(50.0, above=0)
    finger_d: float = opt(0.2, at_least=0)
    force_limit: float = opt(1000.0, above=0)


@dataclass
class SynthesisGains:
    """Wrist stiffness while motion synthesis carries the object (SPEC §2: P 1000), applied through
    the drives by scaling the target error, so the switch is per env at run time; damping stays.
    The scaling is a feedback at the 100 Hz control rate: the rotation drives (P 50, D 0.5) settle
    within one control step, so scaling their error by 1000/50 = 20 diverges (the wrist spins, the
    object is dropped). They keep their own stiffness: ratio 1. The translation drives (time
    constant ~5 steps) take 2.5x stably."""

    wrist_translation_p: float = opt(1000.0, above=0)
    wrist_rotation_p: float = opt(50.0, above=0)  # = gains.wrist_rotation_p


@dataclass
class ActionScaleConfig:
    """Residual action scales per unit action (SPEC §6)."""

    wrist_translation: float = opt(0.001, above=0)  # m, around the reference wrist position
    wrist_rotation: float = opt(0.01, above=0)  # rad, around the current wrist angles
    fingers: float = opt(0.015, above=0)  # rad, around the current finger angles


RESIDUAL_BASES = ("current", "reference")
ACTION_GROUP_NAMES = (
    "wrist_translation",
    "wrist_rotation",
    "fingers",
    "wrist_translation_x",
)  # src.mdp.control.ACTION_GROUPS


@dataclass
class WristActionMode:
    """How a wrist-translation action becomes the push."""

    mode: str = opt(
        "absolute", choices=("absolute", "integrated")
    )  # absolute (paper: the action is the push) | integrated (push += rate x action)
    rate: float = opt(0.1, above=0)  # integrated: action units of push per unit action and step
    # |push| cap per wrist-translation dim, action units, in either mode (null: none, the paper): an
    # absolute push otherwise learns a first-step jab that knocks the fingertip off a light lid
    limit: float | None = opt(None, above=0)
    # how the limit bounds a push p: clip (min(max(p, -limit), limit)) | tanh (limit x tanh(p / limit),
    # a smooth cap: a push beyond it still changes with the action, so PPO's samples there carry signal)
    cap: str = opt("clip", choices=("clip", "tanh"))


@dataclass
class HandConfig:
    """The hand: the shipped open hand (src/assets/hand.py) unless a file says otherwise."""

    name: str = "open"
    hand_length: float = opt(
        0.19, at_least=0.12, at_most=0.26
    )  # m, wrist to middle fingertip; open-hand URDFs are regenerated if it differs
    urdf: str | None = None  # URDF per side ({side} is replaced); null: assets/hands/open_<side>.urdf
    geometry: str | None = None  # FK geometry JSON per side ({side}); null: computed from hand_length
    gains: PDGains = field(default_factory=PDGains)
    synthesis_gains: SynthesisGains = field(default_factory=SynthesisGains)
    residual_base: str = opt(
        "current", choices=RESIDUAL_BASES
    )  # fingers/wrist rotation: residual on the current joints (paper) | on the reference
    # wrist-translation residual: root (paper: the hand's root frame) | opening (the part's opening
    # frame at the reference wrist: +x opens the part; CPU presets)
    wrist_action_frame: str = opt("root", choices=("root", "opening"))
    wrist_action_mode: WristActionMode = field(default_factory=WristActionMode)
    # the action groups the policy drives (wrist_translation, wrist_rotation, fingers, or
    # wrist_translation_x: the opening push alone with wrist_action_frame=opening); the others keep
    # a zero residual on residual_base. null: all (paper)
    action_groups: list[str] | None = opt(None, non_empty=True, each_of=ACTION_GROUP_NAMES)
    action_scales: ActionScaleConfig = field(default_factory=ActionScaleConfig)


@dataclass
class ObjectsConfig:
    """Objects and their references."""

    source: str = opt(
        "procedural", choices=("procedural", "arctic")
    )  # procedural (shipped) | arctic (imported by src.prepare)
    names: list[str] = opt(["box"], non_empty=True)  # objects of the source; gym.make's default is the smallest env
    reference_dir: str | None = None  # <dir>/<reference_split>/<object>.json; null: assets/references/<source>
    reference_split: str = opt("train", choices=("train", "test"))  # train | test (held-out references)
    friction: float = opt(1.0, at_least=0)  # static and dynamic friction of every contact
    # true: an object's articulation targets are kept inside the range its meta.json's
    # articulation_range says its mechanism reaches (src/assets/articulation_range.py);
    # false: every object takes the task's one range, as in the paper
    per_object_range: bool = True
    # rad: a stop on every hinge at this angle (a lid stay) where the mechanism's own upper limit is
    # higher, so a lid pushed just past vertical falls back instead of flipping open for good
    # (experiment=learn_track); null: the mechanism's limits (the paper)
    hinge_stop: float | None = opt(None, above=0)


@dataclass
class Features:
    """Which feature blocks the observation holds."""

    articulation: bool = True  # I_art in the observation (D-Grasp: false)


@dataclass
class ScriptedControl:
    """The scripted controller's law (method=scripted, src/eval/scripted.py)."""

    feed_forward: float = opt(
        MISSING, at_least=0
    )  # m of wrist push along the opening direction, always on while opening
    angle_gain: float = opt(MISSING, at_least=0)  # m per rad of target-angle error
    velocity_gain: float = opt(MISSING, at_least=0)  # m per rad/s of opening speed (damping)
    max_push: float = opt(MISSING, at_least=0)  # m, |push| cap
    squeeze: float = opt(MISSING, at_least=0)  # grasps: extra finger flexion, a fraction of the reference angles


@dataclass
class MethodConfig:
    """The method: observation features and how the wrist follows the part."""

    name: str = "artigrasp"
    features: Features = field(default_factory=Features)
    wrist_angle_lead: float = opt(
        0.0, at_least=0
    )  # rad per step the wrist target leads the part toward ω̄ (0: guidance on the part as it is)
    residual_base: str | None = opt(
        None, choices=RESIDUAL_BASES
    )  # overrides hand.residual_base when set (pd_ik: reference)
    scripted: ScriptedControl | None = None  # method=scripted: the controller's gains


@dataclass
class RewardConfig:
    """Parameters of the reward terms (their weights: the task's reward_weights)."""

    tip_ratio: float = opt(4.0, above=0)  # fingertip keypoints weigh this much more in keypoint_position
    impulse_cap_per_kg: float = opt(5.0, above=0)  # lambda: impulse cap = lambda x m_o (N s per substep)
    clip: float | None = opt(10.0, above=0)  # each weighted term clipped to [-clip, clip] (null: no clip)
    progress_width: float = opt(0.1, above=0)  # rad: w of angle_progress, tanh((target - angle) / w) x angle rate


@dataclass
class GpuMemory:
    """PhysX's GPU buffers, sized once for all sub-scenes together (ManiSkill's GPUMemoryConfig, passed
    as the env's sim config). PhysX only warns when one is too small ("Contact buffer overflow
    detected", "Patch buffer overflow detected", "... foundLostPairsCapacity ...", "Collision stack
    overflow detected") and then drops contacts or pairs: raise the one it names, e.g.
    sim.gpu_memory.max_rigid_contact_count=8388608. The first three are raised from ManiSkill's
    defaults as a start, not yet measured at 4096 envs; the rest are ManiSkill's."""

    max_rigid_contact_count: int = opt(2**22, at_least=1)  # (ManiSkill: 2^19)
    max_rigid_patch_count: int = opt(2**20, at_least=1)  # (ManiSkill: 2^18)
    found_lost_pairs_capacity: int = opt(2**26, at_least=1)  # (ManiSkill: 2^25)
    temp_buffer_capacity: int = opt(
        2**24, at_least=1
    )  # "PxgPinnedHostLinearMemoryAllocator: overflowing initial allocation size"
    heap_capacity: int = opt(2**26, at_least=1)
    found_lost_aggregate_pairs_capacity: int = opt(2**10, at_least=1)
    total_aggregate_pairs_capacity: int = opt(2**10, at_least=1)
    collision_stack_size: int = opt(64 * 64 * 1024, at_least=1)


@dataclass
class SimConfig:
    """The simulator and where the learners run."""

    backend: str = "physx_cpu"  # physx_cpu | physx_cuda (physx_cuda:<index>)
    num_envs: int = opt(1, at_least=1)  # sub-scenes; on CPU, > 1 is that many single-env envs (src.envs.parallel)
    start_method: str = opt(
        "forkserver", choices=("forkserver", "spawn")
    )  # CPU workers (never fork: SAPIEN state must not be inherited)
    env_in_parent: bool = True  # CPU, num_envs > 1: the last env steps in the learner's process, the rest in workers
    device: str = "cpu"  # where the learners run: cpu | cuda (cuda:<index>)
    solver_position_iterations: int = opt(20, at_least=1)
    substeps: int = opt(4, at_least=1)  # PhysX steps per 100 Hz control step (sim_freq = 100 x substeps)
    compile: bool = True  # the step math as one compiled kernel (src/envs/compiled.py); eager without a C++ compiler
    compile_after_steps: int = opt(1000, at_least=0)  # eager steps before compiling: short runs never pay for it
    gpu_memory: GpuMemory = field(default_factory=GpuMemory)  # GPU backend only


@dataclass
class FaultChecks:
    """Per-env checks for an exploded simulation: the env fails (info["fail"]), the trainer resets it
    alone and counts it."""

    joint_limit_margin: float = opt(0.5, at_least=0)  # a joint this far (rad or m) past its limit
    workspace_radius: float = opt(1.5, at_least=0)  # the object this far (m) from its start


@dataclass
class EnvConfig:
    """Everything a task env is built from: the sections of the run config it reads."""

    task: TaskConfig = MISSING
    hand: HandConfig = field(default_factory=HandConfig)
    objects: ObjectsConfig = field(default_factory=ObjectsConfig)
    method: MethodConfig = field(default_factory=MethodConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    faults: FaultChecks = field(default_factory=FaultChecks)


# --- training --------------------------------------------------------------------------------------
@dataclass
class Phase:
    """One curriculum phase (its defaults: phase 1's setting)."""

    name: str = MISSING
    fix_base: bool = True  # base fixed to the table
    shared_env: bool = False  # both hands in one env (else one env per hand)
    init_from_previous: bool = False  # policies (weights, std, optimiser state) start from the previous phase
    # config values this phase trains with, nested like the config (e.g. {objects: {hinge_stop: null},
    # train: {iterations: 250}}): merged over the run's config for this phase only
    overrides: dict[str, Any] = opt({})


@dataclass
class CurriculumConfig:
    """The training phases, in order; a run trains each for train.iterations (or its overrides')."""

    name: str = MISSING
    phases: list[Phase] = opt(MISSING, non_empty=True)


@dataclass
class PPOConfig:
    """rsl-rl PPO (paper Table III / official code)."""

    class_name: str = "PPO"
    learning_rate: float = opt(5.0e-4, above=0)
    schedule: str = opt("adaptive", choices=("adaptive", "fixed"))
    desired_kl: float = opt(0.01, above=0)
    num_learning_epochs: int = opt(4, at_least=1)
    num_mini_batches: int = opt(4, at_least=1)
    clip_param: float = opt(0.2, above=0)
    gamma: float = opt(0.996, above=0, at_most=1)
    lam: float = opt(0.95, at_least=0, at_most=1)
    value_loss_coef: float = opt(0.5, at_least=0)
    entropy_coef: float = opt(0.0, at_least=0)
    max_grad_norm: float = opt(0.5, above=0)
    use_clipped_value_loss: bool = True


@dataclass
class ModelConfig:
    """An rsl-rl model (MLPModel)."""

    class_name: str = "MLPModel"
    hidden_dims: list[int] = opt([128, 128], non_empty=True, at_least=1)
    activation: str = "lrelu"
    obs_normalization: bool = True  # the official code used none; rsl-rl's running normaliser helps here
    distribution_cfg: dict[str, Any] | None = None  # the actor's action distribution (rsl-rl's keys)


def _actor() -> ModelConfig:
    return ModelConfig(
        distribution_cfg={
            "class_name": "GaussianDistribution",
            "init_std": 1.0,
            "std_type": "scalar",
            "std_range": [0.2, 10.0],
        }
    )  # std floored at 0.2 as in the official code


@dataclass
class AgentConfig:
    """rsl-rl settings, one actor-critic per hand."""

    num_steps_per_env: int = opt(
        "${task.episode_length}", at_least=1
    )  # steps per env per PPO iteration (default: one episode, as in the official code)
    obs_groups: dict[str, list[str]] = opt({"actor": ["policy"], "critic": ["policy"]})
    algorithm: PPOConfig = field(default_factory=PPOConfig)
    actor: ModelConfig = field(default_factory=_actor)
    critic: ModelConfig = field(default_factory=ModelConfig)


@dataclass
class LoggerConfig:
    """Where the training scalars go (W&B offline unless set online)."""

    name: str = opt(MISSING, choices=("none", "tensorboard", "wandb"))  # where scalars go
    project: str = "artigrasp"  # wandb project
    mode: str = "offline"  # wandb: set online (and log in) to upload


@dataclass
class ActionStd:
    """Initial exploration std per action group (null: agent.actor.distribution_cfg.init_std)."""

    wrist_translation: float | None = opt(None, above=0)
    wrist_rotation: float | None = opt(None, above=0)
    fingers: float | None = opt(None, above=0)


@dataclass
class TrainSettings:
    """The training loop (src.train)."""

    iterations: int = opt(
        1000, at_least=1
    )  # PPO iterations per phase (one rollout of agent.num_steps_per_env steps each)
    save_interval: int = opt(50, at_least=1)  # checkpoint every N iterations (and at the end)
    log_interval: int = opt(1, at_least=1)  # console line every N iterations
    resume: bool = True  # continue from the last complete checkpoint in this run dir
    init_from: str | None = None  # a phase-1 run dir (or checkpoint dir) to initialise phase 2 from
    export: bool = True  # write TorchScript/ONNX policies at the end of each phase
    torch_threads: int | None = opt(1, at_least=1)  # torch intra-op threads (null: torch's default)
    actor_output_gain: float | None = opt(
        0.01, above=0
    )  # scale of the actor's last layer at init (null: rsl-rl's default init)
    action_std: ActionStd = field(default_factory=ActionStd)
    # start env k's first episode k/N of the way through (rsl-rl's init_at_random_ep_len, evenly
    # spaced): with rollouts shorter than an episode and every env reset together, each PPO batch
    # holds one phase of the episode and the critic chases a different one each update (the
    # paper's rollouts are whole episodes, agent.num_steps_per_env = task.episode_length)
    stagger_episodes: bool = False


@dataclass
class ReferenceNoise:
    """References perturbed as an image-based estimator would (Table IV without image predictions)."""

    noise: str | None = (
        None  # a preset of src/references/noise.py (arcticnet_sf), or an errors.json (null: the references as they are)
    )
    noise_seed: int = 0  # the draw of that noise (per reference; the run's seed does not change it)


@dataclass
class EvalSettings:
    """The evaluation protocols (SPEC §10), after training and in src.evaluate."""

    after_train: bool = False  # run the task's evaluation protocol on the final policies
    protocols: list[str] | None = opt(
        None, non_empty=True
    )  # after_train: these protocols (src/eval/protocols.py; e.g. [grasp,articulate]; null: the task's)
    target_angles: list[float] = opt(
        [0.5, 0.75, 1.0, 1.25, 1.5], non_empty=True
    )  # rad, the articulation protocol's ω̄ per reference
    max_references: int | None = opt(None, at_least=1)  # cap references per object (null: all)
    stochastic: bool = False  # false: the policy's mean action (paper protocol); true: sample from it
    grasp_poses: int = opt(30, at_least=1)  # target 6-DoF poses per grasp reference, drawn from task.target_base
    synthesis_steps: int | None = opt(
        300, at_least=0
    )  # grasp protocol: motion-synthesis steps after task.grasp_steps (null: the task's episode_length)
    fix_base: bool | None = (
        None  # src.evaluate: null: the setting of the checkpoint's phase (phase 1 fixed, phase 2 free)
    )
    use_run_config: bool = True  # src.evaluate: take the env and policy settings from the run's .hydra/config.yaml
    save_motions: bool = False  # src.evaluate: one motion file per trial under <run dir>/motions/ (src/eval/motion.py)


# --- other entry points --------------------------------------------------------------------------
@dataclass
class BenchSettings:
    """The benchmark (src.bench): one row per run, appended to bench.csv in its run dir."""

    object: str | None = "box"  # null: every object of objects.names, sub-scene i holding object i mod their count
    hands: list[str] | None = opt(["right"], non_empty=True, each_of=SIDES)  # null: task.hands
    fix_base: bool = True  # phase-1 setting
    # env: our env vs raw PhysX of the same trajectory; physx: PhysX substeps alone, hands holding
    # still (in-process envs only); inference: + the actors' forward pass; train: whole PPO
    # iterations (rollout, returns, updates). Any subset, in this order. The scene build is always timed.
    measure: list[str] = opt(list(BENCH_MEASURES), non_empty=True, each_of=BENCH_MEASURES)
    steps: int = opt(300, at_least=1)  # control steps per repeat (env) and in total (inference)
    repeats: int = opt(3, at_least=1)
    rollout_steps: int = opt(100, at_least=1)  # train: steps per env per PPO iteration (agent.num_steps_per_env)
    train_iterations: int = opt(3, at_least=1)  # train: timed iterations, after one warm-up iteration
    csv: str | None = None  # also append to this CSV (e.g. bench.csv at the repo root)
    jsonl: str | None = None  # also append each measure's JSON line here as it finishes (what a timeout keeps)
    # e.g. [1,2,4]: one row per sim.num_envs value (on CPU: worker processes), instead of one row
    # at sim.num_envs. For K workers raw_steps_per_s = steps / (sum of worker PhysX seconds / K).
    scaling: list[int] | None = opt(None, non_empty=True, at_least=1)


@dataclass
class GenerateSettings:
    """Generation (src.generate): the composed sequence once per object, chained."""

    objects: list[str] = opt(["box", "laptop"], non_empty=True)  # chained one after another (paper Fig. 8)
    grasp_reference: int = opt(0, at_least=0)  # which of each object's grasp references (index, wraps around)
    articulation_reference: int = opt(0, at_least=0)  # which of its articulation references
    seed: int = 0  # seeds object i's reset (seed + i): the dynamic task draws its target pose and angle
    keyframes: int = opt(4, at_least=0)  # frames side by side in <stem>_keyframes.png (matplotlib; 0: none)
    video: Any = "auto"  # <stem>.mp4 via SAPIEN's renderer: auto (where Vulkan exists) | true | false
    fps: float = opt(25, above=0)  # video frames per second of motion time


@dataclass
class ShippedAssets:
    """src.prepare: rebuild the shipped open hands, procedural objects and their references."""

    enabled: bool | None = None  # null: only when neither arctic.root nor mano.root is given
    root: str | None = None  # null: the repository's assets/ (hands/, objects/procedural/, references/procedural/)


@dataclass
class Coacd:
    """Convex decomposition of the imported parts."""

    threshold: float = opt(0.05, above=0)
    max_hulls: int = opt(16, at_least=1)
    seed: int = 0


@dataclass
class Extraction:
    """References from the ARCTIC sequences."""

    fps: float = opt(30.0, above=0)
    contact_threshold: float = opt(0.005, above=0)  # m, vertex to part surface
    speed_threshold: float = opt(0.05, above=0)  # m/s, base speed of a grasp
    angle_speed_threshold: float = opt(0.1, above=0)  # rad/s, opening speed of an articulation
    smooth_frames: int = opt(5, at_least=1)
    min_frames: int = opt(5, at_least=1)
    max_gap: int = opt(2, at_least=0)
    surface_spacing: float = opt(0.002, above=0)  # m, surface sampling of the parts


@dataclass
class Split:
    """Train/test split of the extracted references."""

    train_fraction: float = opt(0.65, above=0, at_most=1)
    seed: int = 0


@dataclass
class ArcticImport:
    """src.prepare: ARCTIC objects and references from the user's download."""

    root: str | None = None  # ARCTIC's data folder, the one holding meta/ and raw_seqs/
    seqs_dir: str | None = (
        None  # null: <root>/raw_seqs (references and rest poses); or image-based estimates in the same layout
    )
    image_based: bool = False  # marks the references as image-based (provenance) and writes them apart
    references: bool = True  # extract references (needs mano.root too)
    # ARCTIC's extracted predictions (logs/<exp>/eval, extract_predicts.py): image-based references
    # and their mocap twins, arctic/predictions/{image,mocap}/test (Table IV)
    predictions: str | None = None
    masses: dict[str, Any] = opt(
        {}
    )  # per-object overrides, e.g. {box: {top: 0.13, bottom: 1.0}}; default: ArtiGrasp's table
    limits: dict[str, Any] = opt({})  # per-object [lower, upper] rad; default [0, pi], espresso 1.5, ketchup 2.5
    # per-object rest orientation (w, x, y, z), canonical -> world; default: as the object stands
    # in the sequences' first frames, else on its largest flat face
    rest_quats: dict[str, Any] = opt({})
    coacd: Coacd = field(default_factory=Coacd)
    cache_dir: str | None = None  # CoACD hull cache; null: <out>/cache/coacd
    extraction: Extraction = field(default_factory=Extraction)
    split: Split = field(default_factory=Split)


@dataclass
class ManoImport:
    """src.prepare: the MANO hands from the user's MANO_*.pkl."""

    root: str | None = None  # the folder with MANO_RIGHT.pkl / MANO_LEFT.pkl (mano_v1_2/models)
    total_mass: float = opt(0.35, above=0)  # kg per hand, shared by the links by hull volume


#: run-config sections outside the groups (conf/<entry point>.yaml) -> their schema
SECTIONS: dict[str, type] = {
    "train": TrainSettings,
    "references": ReferenceNoise,
    "faults": FaultChecks,
    "eval": EvalSettings,
    "bench": BenchSettings,
    "generate": GenerateSettings,
    "shipped": ShippedAssets,
    "arctic": ArcticImport,
    "mano": ManoImport,
}
#: config group -> its schema (the task group's is per option: TASKS)
GROUPS: dict[str, type] = {
    "hand": HandConfig,
    "objects": ObjectsConfig,
    "method": MethodConfig,
    "reward": RewardConfig,
    "sim": SimConfig,
    "curriculum": CurriculumConfig,
    "agent": AgentConfig,
    "logger": LoggerConfig,
}
