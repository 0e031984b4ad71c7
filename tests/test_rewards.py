"""Reward terms (src.mdp.rewards) on hand-computed tensors, and their weighting (src.mdp.terms)."""

from __future__ import annotations

import math

import pytest
import torch

from src.mdp import rewards
from src.mdp.terms import TERM_NAMES, RewardTerms

TIPS = (4, 8, 12, 16, 20)


def keypoint_scale() -> torch.Tensor:
    s = torch.ones(21)
    s[list(TIPS)] = 4.0
    return s


def close(actual, expected, atol=1e-6):
    torch.testing.assert_close(actual, torch.as_tensor(expected, dtype=actual.dtype), atol=atol, rtol=0)


# --- individual terms -------------------------------------------------------------------
def test_keypoint_position_one_tip_error():
    err = torch.zeros(2, 21, 3)
    err[0, 4, 0] = 0.1  # index tip 10 cm off, scale 4
    out = rewards.keypoint_position(err, keypoint_scale())
    assert out.shape == (2,)
    close(out, [-0.04, 0.0])


def test_keypoint_position_sums_scaled_squared_distances():
    err = torch.zeros(1, 21, 3)
    err[0, 4] = torch.tensor([0.0, 0.06, 0.08])  # tip, |e| = 0.1 -> 4 * 0.01
    err[0, 2] = torch.tensor([0.0, 0.0, 0.2])  # joint, scale 1 -> 0.04
    err[0, 0] = torch.tensor([0.1, 0.1, 0.0])  # wrist, scale 1 -> 0.02
    close(rewards.keypoint_position(err, keypoint_scale()), [-0.10])
    assert rewards.keypoint_position(err, keypoint_scale()).item() <= 0


def test_pose_error_is_the_unsquared_norm():
    err = torch.zeros(2, 48)
    err[0, 0], err[0, 10] = 3.0, -4.0
    close(rewards.pose_error(err), [-5.0, 0.0])


def test_contact_fraction():
    target = torch.zeros(4, 16)
    target[:3, :4] = 1.0  # envs 0-2: four target links; env 3: no targets
    imp = torch.zeros(4, 16)
    imp[0, [0, 2]] = 0.3  # 2 of 4 targets touch
    imp[0, 10] = 1.0  # a non-target contact does not count
    imp[1, :4] = 0.1  # all 4
    imp[2, 4:] = 1.0  # only non-targets
    imp[3, :] = 1.0  # no targets at all
    close(rewards.contact_fraction(target, imp), [0.5, 1.0, 0.0, 0.0])


def test_contact_fraction_zero_impulse_is_no_contact():
    target = torch.ones(1, 16)
    imp = torch.zeros(1, 16)
    imp[0, 0] = 1e-9
    close(rewards.contact_fraction(target, imp), [1.0 / 16])


def test_contact_impulse_sums_target_links_and_caps():
    target = torch.zeros(3, 16)
    target[:, [0, 2]] = 1.0
    imp = torch.zeros(3, 16)
    imp[:, 0], imp[:, 1], imp[:, 2] = 0.3, 5.0, 0.4  # link 1 is not a target
    close(rewards.contact_impulse(target, imp, 10.0), [0.7, 0.7, 0.7])
    close(rewards.contact_impulse(target, imp, 0.5), [0.5, 0.5, 0.5])
    close(rewards.contact_impulse(target, imp, torch.tensor([0.1, 0.7, 2.0])), [0.1, 0.7, 0.7])
    close(rewards.contact_impulse(torch.zeros(3, 16), imp, 0.5), [0.0, 0.0, 0.0])


def test_wrist_velocity():
    close(rewards.wrist_velocity(torch.tensor([[1.0, 2.0, 0.0]]), torch.tensor([[0.0, 0.0, 3.0]])), [-14.0])
    close(rewards.wrist_velocity(torch.zeros(2, 3), torch.zeros(2, 3)), [0.0, 0.0])


def test_object_velocity():
    out = rewards.object_velocity(
        torch.tensor([2.0, -1.0]),
        torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
        torch.tensor([[0.0, 1.0, 1.0], [0.0, 0.0, 0.0]]),
    )
    close(out, [-7.0, -1.0])


def test_angle_error():
    close(rewards.angle_error(torch.tensor([1.0, 1.0, -0.5]), torch.tensor([1.3, 0.7, -0.5])), [-0.3, -0.3, 0.0])


def test_base_displacement():
    init = torch.zeros(2, 3)
    pos = torch.tensor([[0.3, 0.4, 0.0], [0.0, 0.0, 0.0]])
    close(rewards.base_displacement(init, pos), [-0.25, 0.0])
    close(rewards.base_displacement(pos, init), [-0.25, 0.0])


def test_penalties_are_non_positive_and_bonuses_non_negative():
    g = torch.Generator().manual_seed(0)
    n = 64

    def r(*s):
        return torch.randn(*s, generator=g)

    target = (r(n, 16) > 0).float()
    imp = r(n, 16).clamp_min(0)
    assert (rewards.keypoint_position(r(n, 21, 3), keypoint_scale()) <= 0).all()
    assert (rewards.pose_error(r(n, 48)) <= 0).all()
    assert (rewards.wrist_velocity(r(n, 3), r(n, 3)) <= 0).all()
    assert (rewards.object_velocity(r(n), r(n, 3), r(n, 3)) <= 0).all()
    assert (rewards.angle_error(r(n), r(n)) <= 0).all()
    assert (rewards.base_displacement(r(n, 3), r(n, 3)) <= 0).all()
    frac = rewards.contact_fraction(target, imp)
    assert ((frac >= 0) & (frac <= 1)).all()
    assert (rewards.contact_impulse(target, imp, 1.0) >= 0).all()


# --- RewardTerms ----------------------------------------------------------------------------
def test_term_names_cover_the_reward_module():
    assert set(TERM_NAMES) >= {  # the paper's eq. 2-8
        "keypoint_position",
        "pose_error",
        "contact_fraction",
        "contact_impulse",
        "wrist_velocity",
        "object_velocity",
        "angle_error",
        "base_displacement",
    }
    for name in TERM_NAMES:
        assert callable(getattr(rewards, name))


def test_angle_precision_pays_near_the_target_only_and_progress_pays_for_closing_in():
    target = torch.tensor([1.0, 1.0, 1.0, 1.0])
    angle = torch.tensor([1.0, 0.9, 0.5, 1.3])
    close(rewards.angle_precision(target, angle), [1.0, math.exp(-1.0), math.exp(-25.0), math.exp(-9.0)])
    vel = torch.tensor([0.5, 0.5, 0.5, 0.5])  # all opening
    progress = rewards.angle_progress(target, angle, vel)
    assert float(progress[0]) == 0.0  # at the target: no pay for moving
    assert float(progress[2]) == pytest.approx(0.5, rel=1e-4)  # far below: the full speed
    assert float(progress[3]) == pytest.approx(-0.5 * math.tanh(3.0))  # above and still opening: penalised
    wide = rewards.angle_progress(target, angle, vel, progress_width=1.0)  # pay fades on the approach
    assert float(wide[1]) == pytest.approx(0.5 * math.tanh(0.1)) and float(wide[1]) < float(wide[2])


def test_weighted_sum_and_logs():
    terms = RewardTerms({"keypoint_position": 2.0, "contact_fraction": 0.5, "angle_error": 3.0})
    values = {
        "keypoint_position": torch.tensor([-0.04, -1.0]),
        "contact_fraction": torch.tensor([0.5, 1.0]),
        "angle_error": torch.tensor([-0.1, 0.0]),
    }
    total, logs = terms(values)
    close(total, [2 * -0.04 + 0.5 * 0.5 + 3 * -0.1, -2.0 + 0.5])
    assert set(logs) == {"reward/keypoint_position", "reward/contact_fraction", "reward/angle_error"}
    close(logs["reward/keypoint_position"], [-0.08, -2.0])
    close(logs["reward/contact_fraction"], [0.25, 0.5])
    close(logs["reward/angle_error"], [-0.3, 0.0])
    close(sum(logs.values()), total)


def test_each_weighted_term_is_clipped_not_the_total():
    terms = RewardTerms({"pose_error": 100.0, "wrist_velocity": 100.0, "contact_fraction": 30.0}, clip=10.0)
    values = {
        "pose_error": torch.tensor([-1.0, -0.05]),
        "wrist_velocity": torch.tensor([-0.5, 0.0]),
        "contact_fraction": torch.tensor([1.0, 0.2]),
    }
    total, logs = terms(values)
    close(logs["reward/pose_error"], [-10.0, -5.0])
    close(logs["reward/wrist_velocity"], [-10.0, 0.0])
    close(logs["reward/contact_fraction"], [10.0, 6.0])
    close(total, [-10.0, 1.0])


def test_clip_default_is_ten_and_none_disables_it():
    values = {"pose_error": torch.tensor([-1.0])}
    assert RewardTerms({"pose_error": 100.0}).clip == 10.0
    close(RewardTerms({"pose_error": 100.0})(values)[0], [-10.0])
    close(RewardTerms({"pose_error": 100.0}, clip=None)(values)[0], [-100.0])
    close(RewardTerms({"pose_error": 100.0}, clip=2.5)(values)[0], [-2.5])


def test_mask_zeroes_hands_and_their_logs():
    terms = RewardTerms({"pose_error": 1.0, "contact_fraction": 1.0})
    values = {"pose_error": torch.tensor([-1.0, -2.0, -3.0]), "contact_fraction": torch.tensor([0.5, 0.5, 0.5])}
    total, logs = terms(values, mask=torch.tensor([1.0, 0.0, 1.0]))
    close(total, [-0.5, 0.0, -2.5])
    close(logs["reward/pose_error"], [-1.0, 0.0, -3.0])
    close(logs["reward/contact_fraction"], [0.5, 0.0, 0.5])


def test_mask_applies_after_clipping():
    terms = RewardTerms({"pose_error": 100.0}, clip=10.0)
    total, _ = terms({"pose_error": torch.tensor([-1.0, -1.0])}, mask=torch.tensor([0.5, 0.0]))
    close(total, [-5.0, 0.0])


def test_zero_weight_and_absent_terms_are_skipped():
    terms = RewardTerms({"pose_error": 0.0, "angle_error": 1.0, "base_displacement": 2.0})
    values = {
        "pose_error": torch.tensor([float("nan"), -1.0]),  # weight 0: never multiplied in (0 * nan = nan)
        "angle_error": torch.tensor([-0.2, -0.1]),
        # base_displacement absent (fixed base): counts as 0
    }
    total, logs = terms(values)
    close(total, [-0.2, -0.1])
    assert set(logs) == {"reward/angle_error"}
    assert torch.isfinite(total).all()


def test_nothing_applicable_gives_zeros_like_the_values():
    terms = RewardTerms({"pose_error": 0.0})
    total, logs = terms({"pose_error": torch.tensor([-1.0, -2.0], dtype=torch.float64)})
    assert logs == {}
    assert total.dtype == torch.float64
    close(total, [0.0, 0.0])


def test_values_for_unweighted_terms_are_ignored():
    terms = RewardTerms({"angle_error": 1.0})
    total, logs = terms({"angle_error": torch.tensor([-0.5]), "pose_error": torch.tensor([-100.0])})
    close(total, [-0.5])
    assert set(logs) == {"reward/angle_error"}


def test_unknown_term_is_rejected_by_name():
    with pytest.raises(ValueError, match="keypoint_positon"):
        RewardTerms({"keypoint_positon": 1.0, "pose_error": 1.0})
    with pytest.raises(ValueError) as info:
        RewardTerms({"zzz": 1.0, "aaa": 2.0})
    assert "zzz" in str(info.value) and "aaa" in str(info.value)
    assert "keypoint_position" in str(info.value)  # lists the known terms too


def test_weights_are_floats_and_all_known_terms_accepted():
    terms = RewardTerms({name: 1 for name in TERM_NAMES})
    assert all(isinstance(w, float) for w in terms.weights.values())


def test_end_to_end_with_the_real_terms():
    """Weights × the real functions: a hand 10 cm off at one tip, half its targets touched."""
    err = torch.zeros(1, 21, 3)
    err[0, 4, 0] = 0.1
    target = torch.zeros(1, 16)
    target[0, :4] = 1.0
    imp = torch.zeros(1, 16)
    imp[0, :2] = 0.2
    values = {
        "keypoint_position": rewards.keypoint_position(err, keypoint_scale()),
        "contact_fraction": rewards.contact_fraction(target, imp),
        "contact_impulse": rewards.contact_impulse(target, imp, 0.3),
    }
    total, logs = RewardTerms({"keypoint_position": 10.0, "contact_fraction": 1.0, "contact_impulse": 2.0})(values)
    close(logs["reward/keypoint_position"], [-0.4])
    close(logs["reward/contact_fraction"], [0.5])
    close(logs["reward/contact_impulse"], [0.6])
    assert total.item() == pytest.approx(-0.4 + 0.5 + 0.6, abs=1e-6)
    assert not math.isnan(total.item())
