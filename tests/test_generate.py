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
    short = ["task.sequence.grasp_steps=3", "task.sequence.lift_steps=3", "task.sequence.relocate_steps=3",
             "task.sequence.release_steps=2", "task.sequence.transit_steps=3", "task.sequence.articulate_steps=4"]
    main(["generate.objects=[box,laptop]", "task.hands=[right]", f"objects.reference_dir={refs}", *short,
          f"hydra.run.dir={out}"])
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
