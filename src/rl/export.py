"""Export each hand's policy (normaliser included) as TorchScript and ONNX for use outside this project."""

from __future__ import annotations

import warnings
from pathlib import Path

import torch


def export_onnx(model: torch.nn.Module, path: Path) -> None:
    """Write rsl-rl's ONNX form of a policy (``policy.as_onnx(...)``) to ``path`` (opset 18).

    A normaliser and an MLP need nothing that the torch.export-based exporter (torch's default
    since 2.9) adds, and it takes about 3 s on 2 cores (dynamo's trace, then onnxscript's graph
    passes) against about 10 ms for the TorchScript-based one, which torch still ships (with a
    deprecation warning, silenced here). Where it is gone, the default exporter writes the file.
    """
    kwargs = dict(
        export_params=True,
        opset_version=18,
        input_names=model.input_names,
        output_names=model.output_names,
    )
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", category=DeprecationWarning, message=r".*legacy TorchScript-based ONNX")
            torch.onnx.export(model, model.get_dummy_inputs(), str(path), dynamo=False, **kwargs)
    except (TypeError, NotImplementedError, RuntimeError):  # a torch without the TorchScript-based exporter
        torch.onnx.export(model, model.get_dummy_inputs(), str(path), **kwargs)


def export_policies(policies: dict[str, torch.nn.Module], out_dir: Path, onnx: bool = True) -> list[Path]:
    """``policy_<side>.pt`` (TorchScript) and ``policy_<side>.onnx`` per hand in ``out_dir``: each maps
    a (N, obs_dim) observation to (N, 51) actions, the observation normaliser included."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for side, policy in policies.items():
        jit_model = policy.as_jit().to("cpu")
        path = out_dir / f"policy_{side}.pt"
        torch.jit.script(jit_model).save(str(path))
        written.append(path)
        if onnx:
            try:
                path = out_dir / f"policy_{side}.onnx"
                export_onnx(policy.as_onnx(verbose=False).to("cpu").eval(), path)
                written.append(path)
            except Exception as e:  # ONNX tooling is optional at run time; TorchScript is always written
                print(f"[export] ONNX export of the {side} policy skipped: {e}")
    return written
