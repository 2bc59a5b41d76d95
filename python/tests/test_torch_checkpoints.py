"""torch checkpoints as users save them load in one call: a state_dict under a module prefix
(`net.`, `model.`, `module.` from DataParallel), or a training checkpoint dict holding one; every
malformed key or shape is a BadInputError naming it."""

from collections import OrderedDict

import numpy as np
import pytest
import torch

import metampc


class Residual(torch.nn.Module):
    """How the paper's code holds its network: a Sequential as an attribute."""

    def __init__(self) -> None:
        super().__init__()
        torch.manual_seed(3)
        self.net = torch.nn.Sequential(
            torch.nn.Linear(8, 16), torch.nn.ReLU(), torch.nn.Linear(16, 16), torch.nn.ReLU(), torch.nn.Linear(16, 3)
        ).double()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def check_same_function(mlp: metampc.Mlp, module: torch.nn.Module) -> None:
    x = np.random.default_rng(0).normal(size=(5, 8))
    with torch.no_grad():
        expected = module(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(mlp.forward(x), expected, rtol=0, atol=1e-12)


def test_a_prefixed_state_dict_loads_with_its_prefix_detected():
    module = Residual()
    sd = module.state_dict()
    assert next(iter(sd)) == "net.0.weight"
    check_same_function(metampc.mlp_from_state_dict(sd), module)
    check_same_function(metampc.mlp_from_state_dict(sd, prefix="net."), module)
    # DataParallel wraps it once more.
    wrapped = OrderedDict(("module." + k, v) for k, v in sd.items())
    check_same_function(metampc.mlp_from_state_dict(wrapped), module)


@pytest.mark.parametrize("container", ["model_state_dict", "state_dict", None])
def test_a_checkpoint_file_loads_in_one_call(tmp_path, container):
    module = Residual()
    payload = module.state_dict() if container is None else {container: module.state_dict(), "epoch": 7}
    path = tmp_path / "residual.pth"
    torch.save(payload, path)
    check_same_function(metampc.load_torch(path), module)


def test_malformed_keys_and_shapes_name_the_key(tmp_path):
    sd = Residual().state_dict()
    with pytest.raises(metampc.BadInputError, match=r"'net\.0\.weight' does not start with the prefix 'model\.'"):
        metampc.mlp_from_state_dict(sd, prefix="model.")
    odd = OrderedDict(sd)
    odd["net.2.running_mean"] = torch.zeros(16)
    with pytest.raises(metampc.BadInputError, match=r"'net\.2\.running_mean'"):
        metampc.mlp_from_state_dict(odd)
    wrong = OrderedDict(sd)
    wrong["net.2.bias"] = torch.zeros(15)
    with pytest.raises(metampc.BadInputError, match=r"net\.2\.bias: expected shape \(16,\), got \(15,\)"):
        metampc.mlp_from_state_dict(wrong)
    missing = OrderedDict((k, v) for k, v in sd.items() if k != "net.4.bias")
    with pytest.raises(metampc.BadInputError, match=r"net\.4\.bias is missing"):
        metampc.mlp_from_state_dict(missing)
    # The bug this replaces: a bare ValueError from int('net').
    with pytest.raises(metampc.BadInputError):
        metampc.mlp_from_state_dict(OrderedDict(("net.a.weight", torch.zeros(2, 2)) for _ in range(1)))
    torch.save([1, 2, 3], tmp_path / "list.pt")
    with pytest.raises(metampc.WeightsFileError, match="not a state_dict"):
        metampc.load_torch(tmp_path / "list.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(metampc.WeightsFileError, match="not a torch checkpoint"):
        metampc.load_torch(tmp_path / "junk.pt")
    with pytest.raises(metampc.MetampcIOError):
        metampc.load_torch(tmp_path / "absent.pt")
