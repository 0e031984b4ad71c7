"""Export each hand's policy (normaliser included) as TorchScript and ONNX for use outside this project."""

from __future__ import annotations

from pathlib import Path

import torch


def export_policies(policies: dict[str, torch.nn.Module], out_dir: Path, onnx: bool = True) -> list[Path]:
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
                onnx_model = policy.as_onnx(verbose=False).to("cpu").eval()
                path = out_dir / f"policy_{side}.onnx"
                torch.onnx.export(
                    onnx_model,
                    onnx_model.get_dummy_inputs(),
                    str(path),
                    export_params=True,
                    opset_version=18,
                    input_names=onnx_model.input_names,
                    output_names=onnx_model.output_names,
                )
                written.append(path)
            except Exception as e:  # ONNX tooling is optional at run time; TorchScript is always written
                print(f"[export] ONNX export of the {side} policy skipped: {e}")
    return written
