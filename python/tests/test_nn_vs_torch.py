"""The neural core against live PyTorch in float64: forward, losses and gradients, input
Jacobians, Hessian-vector products, optimizers over 100 steps, and MAML meta-steps."""

import numpy as np
import pytest
import torch

import metampc
from metampc.interop import mlp_from_torch, mlp_to_torch

from conftest import assert_torch_close
from torch_reference import flat_grad, torch_maml_step

torch.set_default_dtype(torch.float64)

ACTIVATIONS = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh, "silu": torch.nn.SiLU, "softplus": torch.nn.Softplus}
ARCHITECTURES = [[8, 64, 64, 64, 3], [5, 64, 64, 64, 2], [2, 64, 64, 1], [3, 7, 2]]


def torch_mlp(sizes, activation="relu", seed=0):
    torch.manual_seed(seed)
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
        if i + 2 < len(sizes):
            layers.append(ACTIVATIONS[activation]())
    return torch.nn.Sequential(*layers)


def flat_params(model):
    return torch.cat([p.detach().reshape(-1) for p in model.parameters()])


@pytest.mark.parametrize("sizes", ARCHITECTURES)
@pytest.mark.parametrize("activation", list(ACTIVATIONS))
def test_forward(sizes, activation, rng):
    model = torch_mlp(sizes, activation, seed=len(sizes))
    mlp = mlp_from_torch(model)
    x = rng.normal(size=(17, sizes[0]))
    assert_torch_close(mlp.forward(x), model(torch.from_numpy(x)), "forward")
    assert_torch_close(mlp.forward(x[:1]), model(torch.from_numpy(x[:1])), "forward, batch of one")



def test_inputs_in_any_memory_layout(rng):
    """C order (one copy), Fortran order and strided views (walked entry by entry) give the
    same rows, the same as torch."""
    model = torch_mlp([5, 16, 3], "tanh", seed=3)
    mlp = mlp_from_torch(model)
    x = rng.normal(size=(9, 5))
    expected = mlp.forward(x)
    assert_torch_close(expected, model(torch.from_numpy(x)), "forward")
    wide = rng.normal(size=(9, 10))
    wide[:, ::2] = x
    for layout, view in [("fortran", np.asfortranarray(x)), ("strided", wide[:, ::2]), ("transposed", x.T.copy().T)]:
        assert not view.flags["C_CONTIGUOUS"], layout
        np.testing.assert_array_equal(mlp.forward(view), expected, err_msg=layout)

LOSSES = [
    ("mse", metampc.Loss.mse(), torch.nn.MSELoss()),
    ("l1", metampc.Loss.l1(), torch.nn.L1Loss()),
    ("huber", metampc.Loss.huber(0.3), torch.nn.HuberLoss(delta=0.3)),
]


@pytest.mark.parametrize("name,ours,theirs", LOSSES, ids=[l[0] for l in LOSSES])
@pytest.mark.parametrize("activation", list(ACTIVATIONS))
def test_loss_and_parameter_gradient(name, ours, theirs, activation, rng):
    sizes = [8, 64, 64, 64, 3]
    model = torch_mlp(sizes, activation, seed=3)
    mlp = mlp_from_torch(model)
    x, y = rng.normal(size=(20, 8)), rng.normal(size=(20, 3))
    loss = theirs(model(torch.from_numpy(x)), torch.from_numpy(y))
    loss.backward()
    value, grad = mlp.loss_and_gradient(x, y, ours)
    assert_torch_close(value, loss, f"{name} loss")
    assert_torch_close(grad, flat_grad(model), f"{name} gradient")


def test_backward_gives_parameter_and_input_gradients(rng):
    model = torch_mlp([5, 32, 32, 2], "tanh", seed=4)
    mlp = mlp_from_torch(model)
    x = torch.from_numpy(rng.normal(size=(9, 5))).requires_grad_(True)
    w = rng.normal(size=(9, 2))
    (model(x) * torch.from_numpy(w)).sum().backward()
    mlp.forward(x.detach().numpy())
    param_grad, input_grad = mlp.backward(w)
    assert_torch_close(param_grad, flat_grad(model), "parameter gradient")
    assert_torch_close(input_grad, x.grad, "input gradient")


@pytest.mark.parametrize("activation", list(ACTIVATIONS))
def test_input_jacobian_vs_jacrev(activation, rng):
    model = torch_mlp([8, 64, 64, 64, 3], activation, seed=5)
    mlp = mlp_from_torch(model)
    x = rng.normal(size=8)
    y, jac = mlp.input_jacobian(x)
    expected = torch.func.jacrev(model)(torch.from_numpy(x))
    assert_torch_close(jac, expected, "jacobian")
    assert_torch_close(y, model(torch.from_numpy(x)), "output")


@pytest.mark.parametrize("activation", ["relu", "tanh", "silu"])
def test_hessian_vector_product_vs_double_backward(activation, rng):
    model = torch_mlp([4, 16, 16, 2], activation, seed=6)
    mlp = mlp_from_torch(model)
    x, y = rng.normal(size=(10, 4)), rng.normal(size=(10, 2))
    v = rng.normal(size=mlp.num_params)
    params = list(model.parameters())
    loss = torch.nn.functional.mse_loss(model(torch.from_numpy(x)), torch.from_numpy(y))
    grads = torch.autograd.grad(loss, params, create_graph=True)
    flat = torch.cat([g.reshape(-1) for g in grads])
    hv = torch.autograd.grad(flat @ torch.from_numpy(v), params)
    _, ours = mlp.hessian_vector_product(x, y, v)
    assert_torch_close(ours, torch.cat([h.reshape(-1) for h in hv]), "Hv")


OPTIMIZERS = [
    ("adam", lambda: metampc.Adam(lr=1e-3), lambda p: torch.optim.Adam(p, lr=1e-3)),
    ("adam-wd", lambda: metampc.Adam(lr=3e-3, betas=(0.8, 0.99), eps=1e-6, weight_decay=0.01), lambda p: torch.optim.Adam(p, lr=3e-3, betas=(0.8, 0.99), eps=1e-6, weight_decay=0.01)),
    ("adamw", lambda: metampc.Adam(lr=1e-3, weight_decay=0.05, decoupled_weight_decay=True), lambda p: torch.optim.AdamW(p, lr=1e-3, weight_decay=0.05)),
    ("sgd", lambda: metampc.Sgd(lr=1e-2), lambda p: torch.optim.SGD(p, lr=1e-2)),
    ("sgd-momentum", lambda: metampc.Sgd(lr=1e-2, momentum=0.9, dampening=0.1, weight_decay=1e-3), lambda p: torch.optim.SGD(p, lr=1e-2, momentum=0.9, dampening=0.1, weight_decay=1e-3)),
    ("sgd-nesterov", lambda: metampc.Sgd(lr=1e-2, momentum=0.9, nesterov=True), lambda p: torch.optim.SGD(p, lr=1e-2, momentum=0.9, nesterov=True)),
]


@pytest.mark.parametrize("name,ours,theirs", OPTIMIZERS, ids=[o[0] for o in OPTIMIZERS])
def test_one_hundred_optimizer_steps(name, ours, theirs, rng):
    model = torch_mlp([8, 64, 64, 64, 3], "relu", seed=7)
    mlp = mlp_from_torch(model)
    x, y = rng.normal(size=(20, 8)), rng.normal(size=(20, 3))
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    opt_ours, opt_theirs = ours(), theirs(model.parameters())
    for _ in range(100):
        opt_theirs.zero_grad()
        torch.nn.functional.mse_loss(model(xt), yt).backward()
        opt_theirs.step()
        _, grad = mlp.loss_and_gradient(x, y)
        opt_ours.step(mlp, grad)
    assert_torch_close(mlp.params, flat_params(model), f"{name} parameters after 100 steps")


def test_fit_is_the_same_loop(rng):
    model = torch_mlp([8, 64, 64, 64, 3], "relu", seed=8)
    mlp = mlp_from_torch(model)
    x, y = rng.normal(size=(20, 8)), rng.normal(size=(20, 3))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    for _ in range(20):
        opt.zero_grad()
        torch.nn.functional.mse_loss(model(torch.from_numpy(x)), torch.from_numpy(y)).backward()
        opt.step()
    report = mlp.fit(metampc.Adam(lr=1e-3), x, y, steps=20)
    assert report.steps == 20 and report.loss_after < report.loss_before
    assert_torch_close(mlp.params, flat_params(model), "fit")


@pytest.mark.parametrize("second_order", [True, False], ids=["second-order", "first-order"])
@pytest.mark.parametrize("inner_steps", [1, 3])
@pytest.mark.parametrize("activation", ["relu", "tanh"])
def test_maml_meta_step(second_order, inner_steps, activation, rng):
    sizes = [8, 64, 64, 64, 3]
    model = torch_mlp(sizes, activation, seed=9)
    mlp = mlp_from_torch(model)
    sets = [tuple(rng.normal(size=(20, d)) for d in (8, 3, 8, 3)) for _ in range(10)]
    inner_lr, outer_lr = 1e-2, 1e-3
    order = metampc.MamlOrder.SECOND if second_order else metampc.MamlOrder.FIRST
    maml = metampc.Maml(mlp, inner_lr=inner_lr, inner_steps=inner_steps, order=order, outer_lr=outer_lr)
    objective, grad = maml.meta_gradient(mlp.params, sets)
    report = maml.meta_step_with_sets(mlp, sets)
    ref_loss, ref_grad = torch_maml_step(model, sets, inner_lr, inner_steps, outer_lr, second_order, torch.nn.functional.mse_loss)
    assert_torch_close(objective, ref_loss, "meta-objective")
    assert_torch_close(report.query_loss, ref_loss, "reported query loss")
    assert_torch_close(grad, ref_grad, "meta-gradient")
    assert_torch_close(mlp.params, flat_params(model), "parameters after the meta-step")


def test_maml_with_l1_loss(rng):
    model = torch_mlp([5, 32, 32, 2], "relu", seed=10)
    mlp = mlp_from_torch(model)
    sets = [tuple(rng.normal(size=(20, d)) for d in (5, 2, 5, 2)) for _ in range(4)]
    maml = metampc.Maml(mlp, inner_lr=1e-2, loss=metampc.Loss.l1(), outer_lr=1e-3)
    maml.meta_step_with_sets(mlp, sets)
    torch_maml_step(model, sets, 1e-2, 1, 1e-3, True, torch.nn.functional.l1_loss)
    assert_torch_close(mlp.params, flat_params(model), "L1 meta-step")


def test_maml_consecutive_split_is_a_window_of_one_episode(rng):
    """With `consecutive_episode_len`, a meta-step on one task pool equals torch's MAML step on
    exactly one run of consecutive rows (support, then query right after it), and that run lies
    inside one episode."""
    episode, episodes, k = 8, 2, 3
    x, y = rng.normal(size=(episode * episodes, 4)), rng.normal(size=(episode * episodes, 2))
    model = torch_mlp([4, 6, 2], "tanh", seed=13)
    mlp = mlp_from_torch(model)
    maml = metampc.Maml(mlp, inner_lr=1e-2, support_size=k, query_size=k, outer_lr=1e-3, seed=5,
                        consecutive_episode_len=episode)
    report = maml.meta_step(mlp, [(x, y)])
    matching = []
    for start in range(len(x) - 2 * k + 1):
        candidate = torch_mlp([4, 6, 2], "tanh", seed=13)
        window = (x[start:start + k], y[start:start + k], x[start + k:start + 2 * k], y[start + k:start + 2 * k])
        loss, _ = torch_maml_step(candidate, [window], 1e-2, 1, 1e-3, True, torch.nn.functional.mse_loss)
        # The query loss tells the windows apart; the stepped weights must agree as well.
        if abs(report.query_loss - loss) <= 1e-12 * abs(loss):
            assert_torch_close(mlp.params, flat_params(candidate), "the meta-step on its window")
            matching.append(start)
    assert len(matching) == 1, matching
    assert matching[0] % episode + 2 * k <= episode, f"the window at {matching[0]} crosses an episode's end"
    with pytest.raises(metampc.ConfigurationError, match="episode_len"):
        metampc.Maml(mlp, support_size=k, query_size=k, consecutive_episode_len=2 * k - 1)


def test_sequential_round_trip(rng):
    model = torch_mlp([8, 64, 64, 64, 3], "silu", seed=11)
    mlp = mlp_from_torch(model)
    back = mlp_to_torch(mlp)
    assert [type(m).__name__ for m in back] == [type(m).__name__ for m in model]
    for (k1, v1), (k2, v2) in zip(model.state_dict().items(), back.state_dict().items()):
        assert k1 == k2
        assert torch.equal(v1, v2), k1
    x = torch.from_numpy(rng.normal(size=(4, 8)))
    assert torch.equal(back(x), model(x))
    # A float32 model converts (widened to float64).
    small = torch_mlp([3, 4, 1], "tanh", seed=12).float()
    converted = mlp_from_torch(small)
    assert converted.layer_sizes == [3, 4, 1]
    assert converted.activation == metampc.Activation.TANH


def test_saved_weights_load_in_torch(tmp_path, rng):
    safetensors_torch = pytest.importorskip("safetensors.torch")
    mlp = metampc.Mlp([5, 16, 2], "relu", seed=3)
    path = tmp_path / "w.safetensors"
    mlp.save(path)
    state = safetensors_torch.load_file(str(path))
    model = torch_mlp([5, 16, 2], "relu")
    model.load_state_dict(state)
    x = rng.normal(size=(3, 5))
    assert_torch_close(mlp.forward(x), model(torch.from_numpy(x)), "loaded in torch")
