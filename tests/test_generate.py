"""src.generate: a chained two-object composed sequence runs and writes scorable motion files."""

from __future__ import annotations

import json

from src.eval.motion import load_motion
from src.generate import main
from tests.test_task_design import grasp_reference_dir


def test_a_chained_two_object_sequence_runs_and_its_motions_score(tmp_path):
    refs = grasp_reference_dir(tmp_path / "refs", "box")
    grasp_reference_dir(tmp_path / "refs", "laptop")
    out = tmp_path / "run"
    short = [
        "task.sequence.grasp_steps=3",
        "task.sequence.lift_steps=3",
        "task.sequence.relocate_steps=3",
        "task.sequence.release_steps=2",
        "task.sequence.transit_steps=3",
        "task.sequence.articulate_steps=4",
    ]
    main(
        [
            "generate.objects=[box,laptop]",
            "task.hands=[right]",
            f"objects.reference_dir={refs}",
            *short,
            f"hydra.run.dir={out}",
        ]
    )
    summary = json.loads((out / "sequence.json").read_text())
    assert [s["object"] for s in summary["segments"]] == ["box", "laptop"]
    for seg in summary["segments"]:
        assert seg["stage_steps"] == {"grasp": 3, "lift": 3, "relocate": 3, "release": 2, "transit": 3, "articulate": 4}
        assert seg["pe"] >= 0 and seg["ae"] >= 0 and seg["aae"] >= 0
    chain = load_motion(out / "chain.npz")
    box, laptop = load_motion(out / "0_box.npz"), load_motion(out / "1_laptop.npz")
    assert chain.num_steps == box.num_steps + laptop.num_steps == 2 * 19
    assert (chain.time[1:] > chain.time[:-1]).all()  # one timeline across the objects
    assert chain.metadata["chain"] == ["box", "laptop"] and laptop.metadata["object"] == "laptop"


SHORT = [
    "task.sequence.grasp_steps=3",
    "task.sequence.lift_steps=3",
    "task.sequence.relocate_steps=3",
    "task.sequence.release_steps=2",
    "task.sequence.transit_steps=3",
    "task.sequence.articulate_steps=4",
]


def test_the_chain_gets_keyframes_and_a_saved_motion_gets_its_pictures(tmp_path):
    refs = grasp_reference_dir(tmp_path / "refs", "box")
    out = tmp_path / "run"
    main(
        [
            "generate.objects=[box]",
            "task.hands=[right]",
            f"objects.reference_dir={refs}",
            *SHORT,
            "generate.keyframes=3",
            "generate.video=false",
            f"hydra.run.dir={out}",
        ]
    )
    summary = json.loads((out / "sequence.json").read_text())
    assert summary["pictures"] == {"keyframes": str(out / "chain_keyframes.png")} and not (out / "chain.mp4").exists()
    # the stored root poses let a replay put the hands back where they were
    assert set(load_motion(out / "chain.npz").metadata["segments"][0]["hand_root_pose"]) == {"right"}
    again = tmp_path / "again"
    main(
        [
            f"motion={out / '0_box.npz'}",
            f"objects.reference_dir={refs}",
            "generate.keyframes=2",
            "generate.video=false",
            f"hydra.run.dir={again}",
        ]
    )
    assert (again / "0_box_keyframes.png").stat().st_size > 5_000


def test_bad_generation_inputs_are_one_clear_error(tmp_path, capsys):
    import pytest

    with pytest.raises(SystemExit):
        main(["generate.video=sometimes", f"hydra.run.dir={tmp_path / 'a'}"])
    assert "generate.video=sometimes" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([f"motion={tmp_path / 'missing.npz'}", f"hydra.run.dir={tmp_path / 'b'}"])
    assert "no such file" in capsys.readouterr().err
