"""``python -m src.eval.reference_check [--only NAME ...]``: the reference synthesis, then the grasp protocol.

Synthesizes each procedural object's references as ``python -m src.references.synthesize`` does,
then runs the grasp protocol on every kept grasp with the scripted controller (``method=scripted``:
zero residuals on the reference pose, then motion synthesis) and keeps only the grasps it carries
(the rule: :func:`src.references.protocol_check.keep_carried`), before splitting and writing
``<out>/{train,test}/<object>.json``. It lives in the evaluation layer because it runs an
evaluation; the shipped references were made by ``src.references.synthesize`` alone.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import src.config.store  # noqa: F401  (registers the schemas the configs compose from)
from src.assets.registry import PROCEDURAL_OBJECTS, object_asset
from src.config.compose import CONF_DIR
from src.eval.evaluation import evaluate, protocol_config
from src.references.protocol_check import CHECK_POSES, ProtocolOutcome, keep_carried, outcomes_from_trials
from src.references.schema import load_references, save_references
from src.references.synthesize import format_rates, synthesize_object, write_splits


def scripted_grasp_outcomes(
    object_name: str, references: Sequence, poses: int = CHECK_POSES, seed: int = 0
) -> dict[str, ProtocolOutcome]:
    """Run the grasp protocol with ``method=scripted`` on the grasps of ``references`` (one object's,
    written to a scratch reference folder, both hands in the env) and return their outcomes by name."""
    from hydra import compose, initialize_config_dir

    grasps = [r for r in references if r.kind == "grasp"]
    if not grasps:
        return {}
    with tempfile.TemporaryDirectory(prefix="reference_check_") as tmp:
        save_references(Path(tmp) / "train" / f"{object_name}.json", grasps)
        overrides = [
            "method=scripted",
            "task=grasp",
            "task.hands=[right,left]",
            f"objects.names=[{object_name}]",
            f"objects.reference_dir={tmp}",
            "objects.reference_split=train",
            f"eval.grasp_poses={poses}",
            f"seed={seed}",
        ]
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose(config_name="evaluate", overrides=overrides)
        out = Path(tmp) / "eval"
        evaluate(protocol_config(cfg, "grasp"), None, out, "grasp", fix_base=False)
        with open(out / "trials.csv", newline="") as f:
            return outcomes_from_trials(csv.DictReader(f))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m src.eval.reference_check", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="assets/references/procedural", help="root folder of <out>/{train,test}/")
    parser.add_argument("--only", action="append", choices=PROCEDURAL_OBJECTS, help="object name (repeatable)")
    parser.add_argument("--poses", type=int, default=CHECK_POSES, help="target poses per grasp reference")
    args = parser.parse_args(argv)
    for name in args.only or PROCEDURAL_OBJECTS:
        start = time.perf_counter()
        refs, rates = synthesize_object(object_asset(name))
        refs, protocol_rates = keep_carried(refs, scripted_grasp_outcomes(name, refs, args.poses))
        written = write_splits(Path(args.out), name, refs)
        print(format_rates(name, rates + protocol_rates))
        counts = ", ".join(f"{p.parent.name} {len(load_references(p))}" for p in written)
        print(f"[references] {name}: {counts} references ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
