"""The evaluation protocols (SPEC §10): name -> trials, metrics, episode and base of each.

Everything that depends on which protocol runs reads :data:`PROTOCOLS`: the evaluation (its
trials, episode and base: :mod:`src.eval.evaluation`), the metrics it writes (:func:`trial_metrics`,
:func:`aggregate`), the motion-file check (``metadata["protocol"]``), the preflight check of
``protocol=`` and ``eval.protocols``, and the tables. A protocol runs on the task config of its name
(``conf/task/<name>.yaml``) when the checkpoint trained another task, so a new task that is its own
protocol is one env module, one task YAML (on an existing task's schema) and one
:func:`register_protocol` line below
(docs/architecture.md shows one).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from omegaconf import DictConfig

from src.eval import metrics, trials
from src.eval.metrics import METRIC_NAMES, TrialQuantities, mean, trial_quantities

#: The object's base during a protocol's trials: free, fixed to the table, or as in the training
#: phase of the checkpoint (phase 1 fixed, phase 2 free; without a checkpoint the curriculum's last).
BASE_RULES = ("free", "fixed", "trained")


@dataclasses.dataclass(frozen=True)
class Protocol:
    name: str
    #: (config, the env's references, seed) -> the trials (dicts of reset options and names,
    #: :mod:`src.eval.trials`); the config's ``eval.*`` keys size them.
    trials: Callable[[DictConfig, Sequence, int], list[dict]]
    #: per-trial metrics from the trial's motion quantities
    metrics: Callable[[TrialQuantities], dict[str, float]]
    #: the keys metrics.json averages over trials, in the order printed
    metric_keys: tuple[str, ...]
    base: str
    #: config -> the ``task.*`` keys a trial's episode sets (its length; the composed sequence)
    episode: Callable[[DictConfig], Mapping[str, Any]] = dataclasses.field(default=lambda cfg: {})
    #: per-trial rows -> aggregates that are not means (keys of ``metrics.SUMMARY_NAMES``)
    summary: Callable[[Sequence[dict]], dict[str, float | None]] = dataclasses.field(default=lambda rows: {})

    def fix_base(self, trained: bool | None = None) -> bool:
        """Whether the base is fixed; ``trained``: the checkpoint phase's setting (None: unknown)."""
        if self.base == "trained":
            return True if trained is None else bool(trained)
        return self.base == "fixed"


#: name -> Protocol, in registration order
PROTOCOLS: dict[str, Protocol] = {}


def register_protocol(protocol: Protocol) -> Protocol:
    """Add a protocol; its name and metric keys are checked here rather than after a run."""
    if protocol.name in PROTOCOLS:
        raise ValueError(f"protocol {protocol.name!r} is registered twice")
    unknown = [k for k in protocol.metric_keys if k not in METRIC_NAMES]
    if unknown:
        raise ValueError(
            f"protocol {protocol.name!r}: metric keys {unknown} are not metrics of src.eval.metrics "
            f"(known: {list(METRIC_NAMES)})"
        )
    if protocol.base not in BASE_RULES:
        raise ValueError(f"protocol {protocol.name!r}: base={protocol.base!r}; choose one of {list(BASE_RULES)}")
    PROTOCOLS[protocol.name] = protocol
    return protocol


def get_protocol(name: str, key: str = "protocol") -> Protocol:
    """The protocol ``name``; an unknown one is an error naming ``key`` and the known names."""
    if name not in PROTOCOLS:
        raise ValueError(f"{key}={name!r}: choose one of {list(PROTOCOLS)}")
    return PROTOCOLS[name]


def trial_metrics(motion) -> dict[str, float]:
    """Per-trial metrics of one :class:`~src.eval.motion.Motion` under its ``metadata["protocol"]``,
    and the raw quantities they are made of (``final_pe``, ``final_ae``, ``final_aae``,
    ``mean_displacement``, ``max_lift``, ``max_opening``) for the per-trial CSV."""
    protocol = get_protocol(motion.metadata["protocol"], "metadata protocol")
    quantities = trial_quantities(motion)
    return {**protocol.metrics(quantities), **quantities.raw()}


def aggregate(per_trial: Sequence[dict], protocol: str) -> dict[str, float | None]:
    """Means over trials of the protocol's metric keys; None for no trials."""
    return {k: mean([t[k] for t in per_trial]) for k in get_protocol(protocol).metric_keys}


def summarise(per_trial: Sequence[dict], protocol: str) -> dict[str, float | None]:
    """metrics.json's numbers of a set of trials: the means (:func:`aggregate`) and the protocol's
    other aggregates (its ``summary``)."""
    return {**aggregate(per_trial, protocol), **get_protocol(protocol).summary(per_trial)}


# --- the paper's protocols ----------------------------------------------------------------------
# What the trials draw from is the config's: eval.* sizes them, the protocol's task config
# (task.target_base, task.sequence) holds the ranges that training draws from as well.
def _grasp_trials(cfg: DictConfig, references: Sequence, seed: int) -> list[dict]:
    return trials.grasp_trials(references, cfg.eval.grasp_poses, cfg.task.target_base, seed, cfg.eval.max_references)


def _object_ranges(cfg: DictConfig, references: Sequence) -> dict:
    """object -> its articulation range (``objects.per_object_range``; a run config saved before
    the key existed reads the default, true)."""
    from src.assets.articulation_range import object_ranges  # reads meta.json files

    per_object = bool(cfg.objects.get("per_object_range", True))
    return object_ranges((r.object for r in references), str(cfg.objects.source), per_object)


def _articulation_trials(cfg: DictConfig, references: Sequence, seed: int) -> list[dict]:
    from src.assets.articulation_range import describe_clipping

    angles, ranges = list(cfg.eval.target_angles), _object_ranges(cfg, references)
    for name, object_range in ranges.items():
        line = describe_clipping(name, angles, object_range)
        if line:
            print(f"[eval] {line}", flush=True)
    return trials.articulation_trials(references, angles, cfg.eval.max_references, ranges)


def _dynamic_trials(cfg: DictConfig, references: Sequence, seed: int) -> list[dict]:
    return trials.dynamic_trials(
        references, cfg.task.sequence, seed, cfg.eval.max_references, _object_ranges(cfg, references)
    )


def _grasp_episode(cfg: DictConfig) -> dict:
    """``task.grasp_steps`` of grasping, then ``eval.synthesis_steps`` of motion synthesis (SPEC §10:
    300 + 300; training runs the grasp stage only)."""
    synthesis = cfg.eval.synthesis_steps
    if synthesis is None:
        return {}
    return {"episode_length": int(cfg.task.grasp_steps or cfg.task.episode_length) + int(synthesis)}


def _dynamic_episode(cfg: DictConfig) -> dict:
    """The composed sequence (``task.sequence.compose=true``), as long as the sum of its stages."""
    from src.envs.dynamic import SEQUENCE  # the env's stage names; imported here to keep this module light

    sequence = cfg.task.sequence
    if sequence is None:
        raise ValueError(
            "protocol=dynamic needs task.sequence (the dynamic task's: the stages of the composed sequence)"
        )
    return {"sequence.compose": True, "episode_length": sum(int(sequence[f"{stage}_steps"]) for stage in SEQUENCE)}


register_protocol(
    Protocol(
        "grasp",
        _grasp_trials,
        metrics.grasp_metrics,
        ("suc_g", "pe", "ae", "track_g"),
        base="free",
        episode=_grasp_episode,
    )
)
register_protocol(
    Protocol(
        "articulate",
        _articulation_trials,
        metrics.articulation_metrics,
        ("suc_a", "aae", "sd", "track_a"),
        base="trained",
        summary=metrics.articulation_summary,
    )
)
register_protocol(
    Protocol(
        "dynamic",
        _dynamic_trials,
        metrics.dynamic_metrics,
        ("suc_t", "pe", "ae", "aae"),
        base="free",
        episode=_dynamic_episode,
    )
)
