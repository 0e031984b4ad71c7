"""Grasp references checked under the grasp protocol: kept only where zero residuals carry the object.

The synthesis's own check (:mod:`src.references.grasp_synthesis`) closes the hand and lifts the
object a few centimetres. The grasp protocol asks more of a grasp: motion synthesis carries the
object to a target pose up to 0.45 m up and 0.3 rad turned (SPEC §10). A reference a policy is to
learn from should survive that with no learning at all, so ``python -m src.eval.reference_check``
synthesizes the references, runs the protocol on every kept grasp with the scripted controller
(``method=scripted``: the reference pose, zero residuals, then motion synthesis) and drops those it
does not carry: a reference is kept when its trials lift and hold the object at a rate of at least
:data:`MIN_SUCCESS` and end, on average, within :data:`MAX_POSITION_ERROR` of the target.

:func:`keep_carried` is the rule (pure: outcomes in, references out); the outcomes come from the
evaluation layer above (:func:`src.eval.reference_check.scripted_grasp_outcomes`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

#: least fraction of a reference's grasp-protocol trials that must succeed (Suc.G)
MIN_SUCCESS = 0.9
#: m, largest mean final position error (PE) of a reference's trials
MAX_POSITION_ERROR = 0.05
#: target poses per reference in the check (the protocol's own 30 are many for a synthesis run)
CHECK_POSES = 4


@dataclass(frozen=True)
class ProtocolOutcome:
    """One reference's trials under the grasp protocol: success (Suc.G) and final PE (m) of each."""

    reference: str
    successes: tuple[bool, ...]
    position_errors: tuple[float, ...]

    @property
    def success_rate(self) -> float:
        return sum(self.successes) / len(self.successes) if self.successes else 0.0

    @property
    def mean_position_error(self) -> float:
        return sum(self.position_errors) / len(self.position_errors) if self.position_errors else float("inf")

    def carried(self, min_success: float = MIN_SUCCESS, max_position_error: float = MAX_POSITION_ERROR) -> bool:
        return self.success_rate >= min_success and self.mean_position_error < max_position_error


def keep_carried(
    references: Sequence,
    outcomes: Mapping[str, ProtocolOutcome],
    min_success: float = MIN_SUCCESS,
    max_position_error: float = MAX_POSITION_ERROR,
) -> tuple[list, list[dict]]:
    """The references the protocol keeps (non-grasp ones pass through), and per hand set the grasps
    checked and kept (rate rows as the synthesis prints them). A grasp without an outcome is an error:
    the check ran on other references than it is given."""
    kept, rows = [], {}
    for ref in references:
        if ref.kind != "grasp":
            kept.append(ref)
            continue
        if ref.name not in outcomes:
            raise KeyError(f"grasp reference {ref.name!r} has no grasp-protocol outcome; known: {sorted(outcomes)}")
        hands = "both" if len(ref.active_sides) == 2 else ref.active_sides[0]
        row = rows.setdefault(hands, {"kind": "grasp_protocol", "hands": hands, "tried": 0, "kept": 0})
        row["tried"] += 1
        if outcomes[ref.name].carried(min_success, max_position_error):
            row["kept"] += 1
            kept.append(ref)
    return kept, list(rows.values())


def outcomes_from_trials(rows: Iterable[Mapping[str, str]]) -> dict[str, ProtocolOutcome]:
    """Outcomes per reference from an evaluation's trials.csv rows (``reference``, ``suc_g``, ``final_pe``)."""
    successes: dict[str, list[bool]] = {}
    errors: dict[str, list[float]] = {}
    for row in rows:
        name = row["reference"]
        successes.setdefault(name, []).append(float(row["suc_g"]) > 0.5)
        errors.setdefault(name, []).append(float(row["final_pe"]))
    return {n: ProtocolOutcome(n, tuple(successes[n]), tuple(errors[n])) for n in successes}
