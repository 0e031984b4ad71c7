"""Checks of a composed config that its schema cannot make: files, known names, combinations.

Types, ranges and choices are the schema's (src/config/schema.py; :func:`validate` runs first).
``check_config(cfg, app)`` raises :class:`ConfigError` whose one-line message names the config key
(or file) and the fix; ``app`` is the entry point (train, evaluate, bench, prepare, generate) since
each reads other keys. Files are read the way the run will read them, so a malformed URDF,
reference or checkpoint fails here rather than minutes later inside an env or a worker process.
"""

from __future__ import annotations

import contextlib
import io
import xml.etree.ElementTree as ET
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from src.config.checks import ConfigError, validate

SIM_BACKENDS = ("physx_cpu", "cpu", "physx_cuda", "cuda", "gpu")
CUDA_BACKENDS = ("physx_cuda", "cuda", "gpu")
CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def _value(cfg: DictConfig, key: str):
    return OmegaConf.select(cfg, key, default=None)


# --- pieces --------------------------------------------------------------------------------------
def check_sim(cfg: DictConfig) -> None:
    backend = str(_value(cfg, "sim.backend"))
    base, _, device_id = backend.partition(":")
    if base not in SIM_BACKENDS or (device_id and (base not in CUDA_BACKENDS or not device_id.isdigit())):
        raise ConfigError(f"sim.backend={backend} is unknown; choose physx_cpu (sim=cpu) or physx_cuda (sim=gpu)")
    device = str(_value(cfg, "sim.device"))
    if device != "cpu" and not device.startswith("cuda"):
        raise ConfigError(f"sim.device={device} is unknown; choose cpu or cuda (cuda:<index>)")
    if base in CUDA_BACKENDS or device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            key = f"sim.backend={backend}" if base in CUDA_BACKENDS else f"sim.device={device}"
            raise ConfigError(
                f"{key} needs a CUDA GPU, and torch finds none on this machine; use sim=cpu "
                "(experiment=learn_box is the CPU-scale run)"
            )


def check_hands(cfg: DictConfig, key: str = "task.hands") -> list[str]:
    """The hand sides of ``key`` (the schema has checked the names), each once."""
    hands = [str(h) for h in _value(cfg, key)]
    if len(set(hands)) != len(hands):
        raise ConfigError(f"{key}={hands} names a side twice; each hand appears once")
    return hands


def check_urdf(path: Path, key: str, side: str, fix: str) -> None:
    """The hand URDF exists, parses, and has the 51 joints the env drives."""
    from src.assets.hand import joint_names

    if not path.is_file():
        raise ConfigError(f"{key}: {path} does not exist; {fix}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ConfigError(f"{key}: {path} is not valid URDF XML ({e}); {fix}") from None
    moving = {j.get("name") for j in root.iter("joint") if j.get("type") not in ("fixed", None)}
    expected = set(joint_names(side))
    if moving != expected:
        missing, extra = sorted(expected - moving), sorted(moving - expected)
        raise ConfigError(
            f"{key}: {path} does not have the {len(expected)} joints of the {side} hand "
            f"(missing {missing[:3]}{'...' if len(missing) > 3 else ''}, unexpected "
            f"{extra[:3]}{'...' if len(extra) > 3 else ''}); {fix}"
        )


def check_hand(cfg: DictConfig, hands: list[str]) -> None:
    """The hand's files: a URDF per side with the 51 joints, its FK geometry where it has one."""
    from src.envs.agents import OPEN_HAND_URDF

    urdf, geometry = _value(cfg, "hand.urdf"), _value(cfg, "hand.geometry")
    mano = str(_value(cfg, "hand.name")) == "mano"
    fix = (
        "build the MANO hand with `python -m src.prepare hand=mano mano.root=<dir with MANO_*.pkl>`"
        if mano
        else "point hand.urdf at a hand URDF (hand=open ships one)"
    )
    for side in hands:
        if urdf:
            check_urdf(Path(str(urdf).format(side=side)), "hand.urdf", side, fix)
        else:
            check_urdf(
                Path(OPEN_HAND_URDF[side]), "hand (open)", side, "regenerate it with `python -m src.assets.hand`"
            )
        if geometry:
            path = Path(str(geometry).format(side=side))
            if not path.is_file():
                raise ConfigError(f"hand.geometry: {path} does not exist; {fix}")


def check_objects(cfg: DictConfig, names: list[str] | None = None, hands: list[str] | None = None) -> None:
    """Object assets (URDF + meta.json) and their reference files."""
    from src.assets.registry import SOURCES, object_asset
    from src.envs.references import default_reference_dir, reference_file
    from src.references.schema import load_references

    source = str(_value(cfg, "objects.source"))
    names = [str(n) for n in (names if names is not None else _value(cfg, "objects.names"))]
    bad = [n for n in names if n not in SOURCES[source]]
    if bad:
        raise ConfigError(
            f"objects.names has unknown objects {bad}; known {source} objects: {', '.join(SOURCES[source])}"
        )
    given_dir = _value(cfg, "objects.reference_dir")
    ref_dir = Path(str(given_dir or default_reference_dir(source)))
    ref_key = f"objects.reference_dir={given_dir}" if given_dir else f"references of {source} objects"
    split = str(_value(cfg, "objects.reference_split"))
    for name in dict.fromkeys(names):
        try:
            asset = object_asset(name, source)
            ET.parse(asset.urdf_path)
        except ET.ParseError as e:
            raise ConfigError(
                f"objects.names ({source} {name}): {asset.urdf_path} is not valid URDF XML ({e}); "
                + (
                    "regenerate it with `python -m src.assets.objects`"
                    if source == "procedural"
                    else "re-import it with `python -m src.prepare arctic.root=<dir>`"
                )
            ) from None
        except (OSError, ValueError) as e:
            raise ConfigError(f"objects.names ({source} {name}): {e}") from None
        try:
            load_references(reference_file(ref_dir, split, name))
        except (OSError, ValueError) as e:
            raise ConfigError(f"{ref_key}: {e}") from None


def check_curriculum(cfg: DictConfig) -> None:
    from src.rl.checkpoints import check_checkpoint
    from src.rl.curriculum import init_source, phases_from_config

    with contextlib.redirect_stdout(io.StringIO()):  # its notes are printed once, by the run
        phases = phases_from_config(cfg)
    if phases[0].init_from_previous:
        check_checkpoint(init_source(cfg, phases, 0, run_dir=Path(".")))


def check_reward_terms(cfg: DictConfig) -> None:
    """Every term ``task.reward_weights`` weights is a registered function (src/mdp/rewards.py)."""
    from src.mdp.terms import RewardTerms

    weights = {str(t): w for t, w in (_value(cfg, "task.reward_weights") or {}).items() if w is not None}
    try:
        RewardTerms(weights)
    except ValueError as e:
        raise ConfigError(str(e)) from None


def check_training_sizes(cfg: DictConfig) -> None:
    steps, batches = _value(cfg, "agent.num_steps_per_env"), _value(cfg, "agent.algorithm.num_mini_batches")
    num_envs = _value(cfg, "sim.num_envs") or 1
    if steps and batches and batches > steps * num_envs:
        raise ConfigError(
            f"agent.algorithm.num_mini_batches={batches} is more than the {steps * num_envs} transitions "
            f"per update (agent.num_steps_per_env x sim.num_envs); lower it or raise those"
        )


# --- per entry point -----------------------------------------------------------------------------
def check_train(cfg: DictConfig) -> None:
    check_sim(cfg)
    check_training_sizes(cfg)
    check_reward_terms(cfg)
    hands = check_hands(cfg)
    check_hand(cfg, hands)
    check_objects(cfg, hands=hands)
    check_curriculum(cfg)
    if _value(cfg, "eval.after_train"):
        check_after_train_protocols(cfg)


def _protocols() -> list[str]:
    from src.eval.protocols import PROTOCOLS

    return list(PROTOCOLS)


def check_protocol(cfg: DictConfig) -> None:
    """``protocol=`` (src.evaluate) names a registered protocol."""
    protocol = _value(cfg, "protocol")
    if protocol is not None and str(protocol) not in _protocols():
        raise ConfigError(
            f"protocol={protocol} is unknown; choose one of {', '.join(_protocols())} "
            "(src/eval/protocols.py registers them)"
        )


def check_after_train_protocols(cfg: DictConfig) -> None:
    """The protocols ``eval.after_train`` will run (``eval.protocols``, else the task's own) are
    registered and, where not the trained task, have the task config their trials run on."""
    task = str(_value(cfg, "task.name"))
    listed = _value(cfg, "eval.protocols")
    key = "eval.protocols" if listed else f"task={task} (eval.after_train runs its protocol)"
    for protocol in [str(p) for p in (listed or [task])]:
        if protocol not in _protocols():
            raise ConfigError(
                f"{key}: protocol {protocol!r} is not registered; choose from {', '.join(_protocols())}, "
                "register it in src/eval/protocols.py (register_protocol), or set eval.after_train=false"
            )
        path = CONF_DIR / "task" / f"{protocol}.yaml"
        if protocol != task and not path.is_file():
            raise ConfigError(f"{key}: protocol {protocol!r} runs on the task config {path}, which does not exist")


def check_evaluate(cfg: DictConfig) -> None:
    from src.rl.checkpoints import check_checkpoint

    if _value(cfg, "score"):
        return  # motion files are checked as they are read (src/eval/motion.py)
    from src.eval.methods import POLICY_FREE_METHODS

    if not _value(cfg, "checkpoint") and _value(cfg, "method.name") in POLICY_FREE_METHODS:
        check_sim(cfg)  # PD+IK and the scripted controller have no policy: nothing to load
        check_protocol(cfg)
        return
    if not _value(cfg, "checkpoint"):
        raise ConfigError(
            "checkpoint is not set: pass checkpoint=<training run dir, phase dir or checkpoint dir>, "
            "or method=pd_ik / method=scripted (no learned policy), or score=<motion file or folder>"
        )
    try:
        check_checkpoint(Path(str(cfg.checkpoint)).expanduser())
    except (OSError, ValueError) as e:
        raise ConfigError(f"checkpoint={cfg.checkpoint}: {e}") from None
    check_sim(cfg)
    check_protocol(cfg)
    # task/hand/objects come from the training run's config (eval.use_run_config): checked there.
    if not _value(cfg, "eval.use_run_config"):
        hands = check_hands(cfg)
        check_hand(cfg, hands)
        check_objects(cfg, hands=hands)


def check_bench(cfg: DictConfig) -> None:
    check_sim(cfg)
    check_training_sizes(cfg)
    hands = check_hands(cfg, "bench.hands") if _value(cfg, "bench.hands") else check_hands(cfg)
    check_hand(cfg, hands)
    check_objects(cfg, names=None if cfg.bench.object is None else [str(cfg.bench.object)], hands=hands)


def check_prepare(cfg: DictConfig) -> None:
    """Inputs (arctic.root, mano.root, their files) are read and checked by src.prepare before it
    builds anything; its numbers are the schema's."""


def check_generate(cfg: DictConfig) -> None:
    check_sim(cfg)
    if _value(cfg, "motion"):
        return  # pictures of a saved motion: its hands and objects come from the file (src.viz.replay)
    hands = check_hands(cfg)
    check_hand(cfg, hands)
    check_objects(cfg, names=[str(n) for n in cfg.generate.objects], hands=hands)


CHECKS = {
    "train": check_train,
    "evaluate": check_evaluate,
    "bench": check_bench,
    "prepare": check_prepare,
    "generate": check_generate,
}


def check_config(cfg: DictConfig, app: str) -> None:
    """Raise :class:`ConfigError` (one line: key and fix) for the first problem found: the ranges
    and choices the schema declares, then what only this entry point can check."""
    validate(cfg)
    CHECKS[app](cfg)
