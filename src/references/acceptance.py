"""The acceptance checks of the shipped references, rerun under other physics settings.

    python -m src.references.acceptance [--split test] [--only NAME ...] [--solver-position-iterations 8] [--substeps 2]

For every reference in ``<dir>/<split>/<object>.json`` the check that kept it when it was made
(``src.references.synthesize``) is run again: a grasp's lift-and-hold from the approach it was
recorded from (``grasp_synthesis.run_trial``), an articulation's scripted lift
(``articulation_check.scripted_opening``), a cooperative reference's lift with its holding hand
pressed on the base. Nothing is written; it prints, per object and kind, how many still pass,
and the names of those that fail. This is what tells whether cheaper physics (fewer solver
iterations, fewer substeps) would still keep the references the shipped files hold
(``scripts/physics_settings.py``).

The checks of one object run one after another in its own scene, as in the synthesis, but only
on the kept candidates: the PhysX state a trial leaves behind can nudge the next one, so even at
the shipped settings a reference that passed by a small margin may fail here.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

from src.assets.registry import PROCEDURAL_OBJECTS, object_asset
from src.references.schema import Reference, load_references
from src.references.sim import SimSettings

DEFAULT_DIR = "assets/references/procedural"
SPLITS = ("train", "test")


@dataclass
class CheckResult:
    name: str
    kind: str  # grasp | articulate | cooperative
    passed: bool
    reason: str


def settings_for(solver_position_iterations: int = 20, substeps: int = 4) -> SimSettings:
    """The reference scene's settings for the environment's ``sim.solver_position_iterations`` and
    ``sim.substeps`` (control at 100 Hz, as in the environment)."""
    if solver_position_iterations < 1:
        raise ValueError(f"solver_position_iterations must be >= 1, got {solver_position_iterations}")
    if substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    base = SimSettings()
    return SimSettings(sim_freq=base.control_freq * substeps, solver_position_iterations=solver_position_iterations)


def reference_kind(ref: Reference) -> str:
    if ref.kind == "grasp":
        return "grasp"
    return "cooperative" if ref.provenance.get("method") == "cooperative_hold" else "articulate"


def check_object(name: str, refs: list[Reference], settings: SimSettings) -> list[CheckResult]:
    """Rerun the acceptance check of each of ``refs`` (references of object ``name``), in order."""
    from src.references.articulation_check import holder_approaches, opener_approach, scripted_opening
    from src.references.grasp_synthesis import candidates, run_trial
    from src.references.sim import HandObjectSim

    asset = object_asset(name)
    grasp_candidates = {f"{name}_grasp_{label}_{next(iter(a.values())).name}": a for label, a in candidates(asset)}
    sim = HandObjectSim(asset, ("right", "left"), settings=settings)
    results = []
    for ref in refs:
        kind = reference_kind(ref)
        if kind == "grasp":
            approaches = grasp_candidates.get(ref.name)
            if approaches is None:
                raise ValueError(
                    f"grasp reference {ref.name!r}: no grasp candidate of {name} has this name; "
                    "the shipped files are older than src/references/approaches.py: rerun python -m src.references.synthesize"
                )
            trial = run_trial(sim, approaches)
            results.append(CheckResult(ref.name, kind, trial.kept, trial.reason))
            continue
        if kind == "articulate":
            openers = {s: opener_approach(asset, s, ref.hands[s]) for s in ref.active_sides}
            opening = scripted_opening(sim, openers)
        else:
            opener_side = next(s for s in ref.active_sides if ref.hand_part(s) == "top")
            holder_side = next(s for s in ref.active_sides if s != opener_side)
            holder_name = ref.name.rsplit("_opens_", 1)[-1]
            holder = next((h for h in holder_approaches(asset, holder_side) if h.name == holder_name), None)
            if holder is None:
                raise ValueError(f"cooperative reference {ref.name!r}: no holding approach {holder_name!r} of {name}")
            opener = opener_approach(asset, opener_side, ref.hands[opener_side])
            opening = scripted_opening(sim, {opener_side: opener}, holder)
        results.append(CheckResult(ref.name, kind, opening.kept, opening.reason))
    return results


def check_shipped(
    reference_dir: str | Path = DEFAULT_DIR,
    splits=("test",),
    objects=PROCEDURAL_OBJECTS,
    settings: SimSettings | None = None,
) -> dict[str, list[CheckResult]]:
    """object -> its references' check results, the references of ``splits`` in file order
    (``settings`` None: the shipped ones)."""
    settings = settings or SimSettings()
    out = {}
    for name in objects:
        refs = []
        for split in splits:
            path = Path(reference_dir) / split / f"{name}.json"
            if not path.is_file():
                raise FileNotFoundError(f"{path} is missing: run python -m src.references.synthesize")
            refs += load_references(path)
        out[name] = check_object(name, refs, settings)
    return out


def summary(results: dict[str, list[CheckResult]]) -> dict:
    """Counts passed / checked per kind and in all, and the names that failed with why."""
    kinds: dict[str, dict] = {}
    failed = []
    for rows in results.values():
        for r in rows:
            row = kinds.setdefault(r.kind, {"passed": 0, "checked": 0})
            row["checked"] += 1
            row["passed"] += int(r.passed)
            if not r.passed:
                failed.append(f"{r.name}: {r.reason}")
    return {
        "passed": sum(k["passed"] for k in kinds.values()),
        "checked": sum(k["checked"] for k in kinds.values()),
        "kinds": kinds,
        "failed": failed,
    }


def parse_args(argv=None) -> tuple[argparse.Namespace, SimSettings]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", default=DEFAULT_DIR, help="references root: <dir>/<split>/<object>.json")
    parser.add_argument("--split", action="append", choices=SPLITS, help="split to check (repeatable; default test)")
    parser.add_argument("--only", action="append", choices=PROCEDURAL_OBJECTS, help="object name (repeatable)")
    parser.add_argument("--solver-position-iterations", type=int, default=SimSettings().solver_position_iterations)
    parser.add_argument("--substeps", type=int, default=SimSettings().substeps, help="PhysX steps per 100 Hz step")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON line")
    args = parser.parse_args(argv)
    try:
        settings = settings_for(args.solver_position_iterations, args.substeps)
    except ValueError as error:
        parser.error(str(error).replace("solver_position_iterations", "--solver-position-iterations"))
    return args, settings


def main(argv=None) -> dict:
    args, settings = parse_args(argv)
    results = check_shipped(args.dir, tuple(args.split or ("test",)), args.only or PROCEDURAL_OBJECTS, settings)
    doc = summary(results)
    if args.json:
        print(json.dumps(doc), flush=True)
        return doc
    for name, rows in results.items():
        counts = {}
        for r in rows:
            c = counts.setdefault(r.kind, [0, 0])
            c[0] += int(r.passed)
            c[1] += 1
        text = ", ".join(f"{kind} {p}/{n}" for kind, (p, n) in counts.items())
        print(f"[acceptance] {name:16s} {text}")
    for line in doc["failed"]:
        print(f"[acceptance] failed {line}")
    print(
        f"[acceptance] {doc['passed']}/{doc['checked']} pass (solver_position_iterations "
        f"{settings.solver_position_iterations}, substeps {settings.substeps})",
        flush=True,
    )
    return doc


if __name__ == "__main__":
    main()
