"""The synthesis's grasp-protocol check (src/references/protocol_check.py): a grasp reference is kept
only when the scripted controller's grasp-protocol trials carry the object; the rule on stub outcomes."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from src.references.protocol_check import ProtocolOutcome, keep_carried, outcomes_from_trials


def ref(name, kind="grasp", sides=("right",)):
    return SimpleNamespace(name=name, kind=kind, active_sides=sides)


def outcome(name, successes, errors):
    return ProtocolOutcome(name, tuple(successes), tuple(errors))


def test_a_grasp_is_kept_only_when_its_trials_lift_and_end_near_the_target():
    refs = [
        ref("carried"),
        ref("dropped_once"),  # 3 of 4 lifted: 0.75 < 0.9
        ref("lifted_far_off"),  # every trial lifted, but 6 cm from the target on average
        ref("both_carried", sides=("right", "left")),
        ref("lift_lid", kind="articulate"),  # articulation references are not the check's
    ]
    outcomes = {
        "carried": outcome("carried", [True] * 4, [0.01, 0.02, 0.03, 0.02]),
        "dropped_once": outcome("dropped_once", [True, True, False, True], [0.01, 0.02, 0.4, 0.02]),
        "lifted_far_off": outcome("lifted_far_off", [True] * 4, [0.06] * 4),
        "both_carried": outcome("both_carried", [True] * 2, [0.049, 0.049]),
    }
    kept, rates = keep_carried(refs, outcomes)
    assert [r.name for r in kept] == ["carried", "both_carried", "lift_lid"]
    assert rates == [
        {"kind": "grasp_protocol", "hands": "right", "tried": 3, "kept": 1},
        {"kind": "grasp_protocol", "hands": "both", "tried": 1, "kept": 1},
    ]
    # The thresholds are the rule's arguments: a looser PE bound keeps the far-off grasp too.
    assert "lifted_far_off" in [r.name for r in keep_carried(refs, outcomes, max_position_error=0.1)[0]]


def test_a_grasp_the_check_did_not_run_is_an_error_naming_it():
    with pytest.raises(KeyError, match="unchecked"):
        keep_carried([ref("unchecked")], {})


def test_outcomes_are_read_per_reference_from_the_evaluations_trials():
    rows = [
        {"reference": "a", "suc_g": "1.0", "final_pe": "0.02"},
        {"reference": "b", "suc_g": "0.0", "final_pe": "0.5"},
        {"reference": "a", "suc_g": "0.0", "final_pe": "0.3"},
    ]
    outcomes = outcomes_from_trials(rows)
    assert outcomes["a"].success_rate == 0.5 and outcomes["a"].mean_position_error == pytest.approx(0.16)
    assert not outcomes["a"].carried() and not outcomes["b"].carried()
