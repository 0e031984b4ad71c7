"""The exported policies (src.rl.export): files a user loads without this project give the actions
the trained policy gives, its observation normaliser included."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from src.rl.export import export_policies

OBS_DIM, ACTION_DIM = 9, 4


@pytest.fixture
def policy() -> MLPModel:
    torch.manual_seed(0)
    obs = TensorDict({"policy": torch.zeros(2, OBS_DIM)}, batch_size=[2])
    model = MLPModel(
        obs,
        {"actor": ["policy"]},
        "actor",
        ACTION_DIM,
        hidden_dims=[16, 16],
        activation="elu",
        obs_normalization=True,
        distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0, "std_type": "scalar"},
    )
    # Statistics far from (0, 1), so an export that dropped the normaliser would show.
    model.update_normalization(TensorDict({"policy": 3.0 + 2.0 * torch.randn(64, OBS_DIM)}, batch_size=[64]))
    return model.eval()


def expected_actions(policy: MLPModel, x: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return policy(TensorDict({"policy": x}, batch_size=[x.shape[0]]))


def test_torchscript_policy_gives_the_policys_actions(policy, tmp_path):
    written = export_policies({"right": policy}, tmp_path)
    assert tmp_path / "policy_right.pt" in written
    loaded = torch.jit.load(str(tmp_path / "policy_right.pt"))
    x = 3.0 + torch.randn(5, OBS_DIM)
    with torch.no_grad():
        torch.testing.assert_close(loaded(x), expected_actions(policy, x))


def test_onnx_policy_gives_the_policys_actions(policy, tmp_path):
    onnx = pytest.importorskip("onnx")
    from onnx.reference import ReferenceEvaluator

    written = export_policies({"left": policy}, tmp_path)
    path = tmp_path / "policy_left.onnx"
    assert path in written
    model = onnx.load(str(path))
    onnx.checker.check_model(model)
    assert [i.name for i in model.graph.input] == ["obs"]
    assert [o.name for o in model.graph.output] == ["actions"]
    x = 3.0 + torch.randn(1, OBS_DIM)
    (actions,) = ReferenceEvaluator(model).run(None, {"obs": x.numpy()})
    np.testing.assert_allclose(actions, expected_actions(policy, x).numpy(), rtol=1e-5, atol=1e-5)


def test_export_without_onnx_writes_torchscript_only(policy, tmp_path):
    written = export_policies({"right": policy}, tmp_path, onnx=False)
    assert written == [tmp_path / "policy_right.pt"]
