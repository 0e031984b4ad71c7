"""src.viz.tracking: curves over transitions and the target-vs-final scatter, from run files."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from src.viz.tracking import episode_curves, plot_tracking, running_mean, trial_angles


def write_csv(path, rows):
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def test_running_mean_skips_iterations_where_no_episode_ended():
    x = np.arange(6.0)
    y = np.array([1.0, np.nan, 3.0, np.nan, 5.0, 7.0])
    xs, ys = running_mean(x, y, window=2)
    np.testing.assert_allclose(xs, [2.0, 4.0, 5.0])
    np.testing.assert_allclose(ys, [2.0, 4.0, 6.0])


def test_curves_and_scatter_from_a_training_run_and_an_evaluation(tmp_path):
    run, ev = tmp_path / "run", tmp_path / "eval"
    run.mkdir()
    ev.mkdir()
    write_csv(
        run / "progress_phase1.csv",
        [
            {
                "iteration": i,
                "total_steps": 100 * i,
                "right/reward": 0.0,
                "right/episode/angle_error": 1.0 - 0.1 * i if i % 3 == 0 else "",
                "right/episode/success": 1.0 if i % 3 == 0 else "",
            }
            for i in range(1, 10)
        ],
    )
    write_csv(
        ev / "trials.csv",
        [{"trial": i, "target_angle": t, "final_angle": 0.9 * t} for i, t in enumerate((0.5, 1.0, 1.5))],
    )
    curves = episode_curves(run)
    np.testing.assert_allclose(curves["angle_error"][0], [900.0])  # 3 logged points, one full window... of 3
    np.testing.assert_allclose(curves["angle_error"][1], [np.mean([0.7, 0.4, 0.1])])
    target, final = trial_angles(ev)
    np.testing.assert_allclose(final / target, 0.9)
    out = plot_tracking([run], [ev], tmp_path / "fig" / "tracking.png", labels=["learned", "eval"])
    assert out.is_file() and out.stat().st_size > 1000


def test_a_later_phase_continues_the_curves_after_the_phase_before(tmp_path):
    for phase, errors in (("phase1", [0.9, 0.8]), ("phase1_no_stop", [0.2, 0.1])):
        rows = [
            {"iteration": i + 1, "total_steps": 400 * (i + 1), "right/episode/angle_error": e}
            for i, e in enumerate(errors)
        ]
        write_csv(tmp_path / f"progress_{phase}.csv", rows)
    x, y = episode_curves(tmp_path)["angle_error"]
    # one window over the four logged points, ending where the second phase's transitions count on
    # from the first's 800 (its own counter restarts at 400)
    np.testing.assert_allclose(x, [1600.0])
    np.testing.assert_allclose(y, [0.5])


def test_an_evaluation_of_another_protocol_is_named(tmp_path):
    write_csv(tmp_path / "trials.csv", [{"trial": 0, "target_angle": 0.0, "suc_g": 1.0}])
    with pytest.raises(ValueError, match="protocol=articulate"):
        trial_angles(tmp_path)
