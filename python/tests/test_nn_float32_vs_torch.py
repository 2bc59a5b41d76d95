"""float32 networks against live PyTorch in float32: forward, backward (parameter and input
gradients), input Jacobians (jacrev), Hessian-vector products (double backward), 20 Adam steps
of fine-tuning and a second-order MAML step; then the typed errors of mixing dtypes.

Tolerances. metampc and torch compute the same float32 sums of products in different orders
(metampc's SIMD kernels, torch's MKL/oneDNN sgemm), so they differ by rounding only. Two
criteria, each test printing its measured errors:

1. A priori, a worst case (the single-pass workloads). A sum of n terms computed in float32 in
   any order lies within gamma_n * sum|terms| of the exact sum, gamma_n = n u / (1 - n u),
   u = 2^-24 (Higham, Accuracy and Stability of Numerical Algorithms, 3.1). The sums |terms| of
   every sum of a pass are what the same pass computes on the *magnitude network*: weights |W|,
   inputs |x|, output gradients |g|, ReLU (the identity there: every pre-activation is
   positive), run by torch in float64. Through L layers the errors of the layers' sums add up,
   propagated by factors the magnitude network bounds (|tanh'| <= 1), so each output of a
   float32 pass lies within C N u M of the exact value: M the magnitude network's output, N the
   terms of the pass's sums over all layers (forward: the sum of fan_in + 1; a backward adds
   the fan_outs and the batch; a Hessian-vector product has twice a backward's), C = 4 for the
   activations' own rounding (as crates/metampc-nn/tests/integration/float32.rs, which holds metampc's
   float32 to its float64 with that bound). Two float32 evaluations are then within
   2 C N u M of each other, entry by entry. This bound cannot fail spuriously, and it is loose:
   the measured errors are 1e-4 to 1e-7 of it (sums of random-sign terms cancel; the magnitude
   network's gains exceed the network's), so even a bfloat16 run passes it.

2. Measured against the exact value (every workload). The reference is torch in float64 on the
   same weights and data: exact by comparison (its errors are 2^29 times smaller). metampc's
   largest float32 error against it must be at most K = 8 times torch's own (floored at
   u max|reference|, for a torch result that is exact by luck). Both are float32 evaluations of
   the same operations differing only in the order of the sums, so their errors are of one
   size: on this machine the ratio is 0.5 to 2.5 across seeds and workloads (5 for the HVP's
   loss, a mean of 60 squares that torch sums pairwise: 5 ulps); K = 8 leaves room for another
   machine's torch kernels summing in another order. This one can fail: a bfloat16
   run (`test_the_criteria_catch_a_coarser_computation`) and a 1% wrong learning rate
   (`test_the_criteria_catch_a_wrong_learning_rate`) miss it by orders of magnitude.
"""

import numpy as np
import pytest
import torch

import metampc
from metampc.interop import mlp_from_torch, mlp_to_torch

from torch_reference import torch_maml_step

U = 2.0**-24
C = 4.0
SIZES = [8, 64, 64, 64, 3]
BATCH = 20
ACTIVATIONS = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}


def torch_mlp(sizes, activation, seed, dtype=torch.float32):
    torch.manual_seed(seed)
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(torch.nn.Linear(sizes[i], sizes[i + 1], dtype=dtype))
        if i + 2 < len(sizes):
            layers.append(ACTIVATIONS[activation]())
    return torch.nn.Sequential(*layers)


def widened(model, activation="relu", absolute=False):
    """`model` in float64 (exactly its float32 weights), or its magnitude network (|W|, ReLU)."""
    sizes = [model[0].in_features] + [m.out_features for m in model[0::2]]
    out = torch_mlp(sizes, "relu" if absolute else activation, 0, torch.float64)
    with torch.no_grad():
        for a, b in zip(out.parameters(), model.parameters()):
            a.copy_(b.double().abs() if absolute else b.double())
    return out


def forward_terms(sizes):
    return sum(i + 1 for i in sizes[:-1])


def backward_terms(sizes, batch):
    return forward_terms(sizes) + sum(sizes[1:]) + batch


def check_bound(what, ours, theirs, magnitude, terms):
    """Every entry within 2 C N u M; returns the largest error as a fraction of its bound."""
    ours, theirs = np.asarray(ours, np.float64), np.asarray(theirs.detach().numpy(), np.float64)
    magnitude = magnitude.detach().numpy() if hasattr(magnitude, "detach") else np.asarray(magnitude)
    assert ours.shape == theirs.shape, f"{what}: shape {ours.shape} vs {theirs.shape}"
    bound = 2 * C * terms * U * magnitude
    error = np.abs(ours - theirs)
    worst = float(np.max(error / bound))
    print(f"{what}: metampc vs torch {error.max():.3e}, {worst:.2e} of the worst-case bound")
    assert np.all(error <= bound), f"{what}: error {error.max():.3e} exceeds the bound at {np.argmax(error / bound)}"
    return worst


K = 8.0


def max_error(a, b):
    a = a.detach().numpy() if hasattr(a, "detach") else a
    b = b.detach().numpy() if hasattr(b, "detach") else b
    return float(np.max(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64))))


def check_accuracy(what, ours, torch32, reference):
    """metampc's float32 error against the float64 reference is at most K times torch's."""
    reference = reference.detach().numpy() if hasattr(reference, "detach") else np.asarray(reference)
    ours_error, torch_error = max_error(ours, reference), max_error(torch32, reference)
    allowed = K * max(torch_error, U * float(np.max(np.abs(reference))))
    print(f"{what}: error vs float64 metampc {ours_error:.3e}, torch {torch_error:.3e} "
          f"(ratio {ours_error / max(torch_error, 1e-300):.2f}); metampc vs torch {max_error(ours, torch32):.3e}")
    assert ours_error <= allowed, f"{what}: error {ours_error:.3e} exceeds {K:g} x torch's {torch_error:.3e}"


def flat(tensors):
    return torch.cat([t.reshape(-1) for t in tensors])


def data(rng, *shape, scale=1.0):
    return (scale * rng.normal(size=shape)).astype(np.float32)


@pytest.fixture
def rng():
    return np.random.default_rng(2024)


@pytest.mark.parametrize("activation", list(ACTIVATIONS))
def test_forward(activation, rng):
    model = torch_mlp(SIZES, activation, seed=1)
    mlp = mlp_from_torch(model, dtype="float32")
    assert mlp.dtype == metampc.Dtype.FLOAT32
    np.testing.assert_array_equal(mlp.params, flat(model.parameters()).detach().numpy())
    x = data(rng, BATCH, SIZES[0])
    ours = mlp.forward(x)
    assert ours.dtype == np.float32
    with torch.no_grad():
        theirs = model(torch.from_numpy(x))
        magnitude = widened(model, absolute=True)(torch.from_numpy(np.abs(x)).double())
        reference = widened(model, activation)(torch.from_numpy(x).double())
    check_bound(f"{activation} forward", ours, theirs, magnitude, forward_terms(SIZES))
    check_accuracy(f"{activation} forward", ours, theirs, reference)


def test_backward_parameter_and_input_gradients(rng):
    model = torch_mlp(SIZES, "tanh", seed=2)
    mlp = mlp_from_torch(model, dtype="float32")
    x, g = data(rng, BATCH, SIZES[0]), data(rng, BATCH, SIZES[-1])
    xt = torch.from_numpy(x).requires_grad_(True)
    (model(xt) * torch.from_numpy(g)).sum().backward()
    mlp.forward(x)
    param_grad, input_grad = mlp.backward(g)
    assert param_grad.dtype == input_grad.dtype == np.float32
    mag, ref = widened(model, absolute=True), widened(model, "tanh")
    xm = torch.from_numpy(np.abs(x)).double().requires_grad_(True)
    (mag(xm) * torch.from_numpy(np.abs(g)).double()).sum().backward()
    xr = torch.from_numpy(x).double().requires_grad_(True)
    (ref(xr) * torch.from_numpy(g).double()).sum().backward()
    terms = backward_terms(SIZES, BATCH)
    theirs = flat(p.grad for p in model.parameters())
    check_bound("parameter gradient", param_grad, theirs, flat(p.grad for p in mag.parameters()), terms)
    check_bound("input gradient", input_grad, xt.grad, xm.grad, terms)
    check_accuracy("parameter gradient", param_grad, theirs, flat(p.grad for p in ref.parameters()))
    check_accuracy("input gradient", input_grad, xt.grad, xr.grad)


def test_input_jacobian_vs_jacrev(rng):
    model = torch_mlp(SIZES, "tanh", seed=3)
    mlp = mlp_from_torch(model, dtype="float32")
    x = data(rng, SIZES[0])
    y, jac = mlp.input_jacobian(x)
    assert jac.dtype == y.dtype == np.float32
    theirs = torch.func.jacrev(model)(torch.from_numpy(x))
    magnitude = torch.func.jacrev(widened(model, absolute=True))(torch.from_numpy(np.abs(x)).double())
    reference = torch.func.jacrev(widened(model, "tanh"))(torch.from_numpy(x).double())
    check_bound("input Jacobian", jac, theirs, magnitude, backward_terms(SIZES, 1))
    check_accuracy("input Jacobian", jac, theirs, reference)
    with torch.no_grad():
        out_mag = widened(model, absolute=True)(torch.from_numpy(np.abs(x)).double())
        check_bound("Jacobian's output", y, model(torch.from_numpy(x)), out_mag, forward_terms(SIZES))


def hvp(model, x, t, v):
    params = list(model.parameters())
    loss = torch.nn.functional.mse_loss(model(x), t)
    grads = torch.autograd.grad(loss, params, create_graph=True)
    return loss, flat(torch.autograd.grad(flat(grads) @ v, params))


def test_hessian_vector_product_vs_double_backward(rng):
    """ReLU (no sigma'' term), so the magnitude network with direction |v| and targets -|t|
    (every |y - t| then bounded) bounds every sum of the four passes."""
    model = torch_mlp(SIZES, "relu", seed=4)
    mlp = mlp_from_torch(model, dtype="float32")
    x, t, v = data(rng, BATCH, SIZES[0]), data(rng, BATCH, SIZES[-1]), data(rng, mlp.num_params, scale=0.1)
    loss, ours = mlp.hessian_vector_product(x, t, v)
    assert ours.dtype == np.float32 and isinstance(loss, float)
    their_loss, theirs = hvp(model, torch.from_numpy(x), torch.from_numpy(t), torch.from_numpy(v))
    mag_loss, magnitude = hvp(widened(model, absolute=True), torch.from_numpy(np.abs(x)).double(),
                              -torch.from_numpy(np.abs(t)).double(), torch.from_numpy(np.abs(v)).double())
    ref_loss, reference = hvp(widened(model), torch.from_numpy(x).double(), torch.from_numpy(t).double(),
                              torch.from_numpy(v).double())
    terms = 2 * backward_terms(SIZES, BATCH)
    check_bound("Hessian-vector product", ours, theirs, magnitude, terms)
    check_bound("its loss", np.array(loss), their_loss, mag_loss, terms)
    check_accuracy("Hessian-vector product", ours, theirs, reference)
    check_accuracy("its loss", np.array(loss), their_loss, ref_loss)


def test_the_criteria_catch_a_coarser_computation(rng):
    """The measured criterion is not vacuous: the same network computed in bfloat16 misses it
    by orders of magnitude (the worst-case bound, loose, lets it pass)."""
    model = torch_mlp(SIZES, "tanh", seed=1)
    x = data(rng, BATCH, SIZES[0])
    with torch.no_grad():
        fine = model(torch.from_numpy(x))
        magnitude = widened(model, absolute=True)(torch.from_numpy(np.abs(x)).double())
        reference = widened(model, "tanh")(torch.from_numpy(x).double())
        coarse = model.to(torch.bfloat16)(torch.from_numpy(x).to(torch.bfloat16)).float()
    check_bound("bfloat16 forward", coarse.numpy(), fine, magnitude, forward_terms(SIZES))
    with pytest.raises(AssertionError, match="exceeds 8 x torch's"):
        check_accuracy("bfloat16 forward", coarse.numpy(), fine, reference)


def torch_fine_tune(model, x, y, lr, steps=20):
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    for _ in range(steps):
        opt.zero_grad()
        torch.nn.functional.mse_loss(model(x), y).backward()
        opt.step()
    return flat(model.parameters())


def fine_tune_runs(rng, lr_ours=1e-3):
    model = torch_mlp(SIZES, "tanh", seed=5)
    mlp = mlp_from_torch(model, dtype="float32")
    reference = widened(model, "tanh")
    x, y = data(rng, BATCH, SIZES[0]), data(rng, BATCH, SIZES[-1], scale=0.5)
    adam = metampc.Adam(lr=lr_ours)
    report = mlp.fit(adam, x, y, steps=20)
    assert report.steps == 20 and report.loss_after < report.loss_before
    assert adam.moments()[0].dtype == np.float32
    torch32 = torch_fine_tune(model, torch.from_numpy(x), torch.from_numpy(y), 1e-3)
    ref = torch_fine_tune(reference, torch.from_numpy(x).double(), torch.from_numpy(y).double(), 1e-3)
    return mlp.params, torch32, ref


def test_twenty_adam_steps_of_fine_tuning(rng):
    ours, torch32, ref = fine_tune_runs(rng)
    assert ours.dtype == np.float32
    check_accuracy("20 Adam steps", ours, torch32, ref)


def test_the_criteria_catch_a_wrong_learning_rate(rng):
    ours, torch32, ref = fine_tune_runs(rng, lr_ours=1.01e-3)
    with pytest.raises(AssertionError, match="exceeds 8 x torch's"):
        check_accuracy("20 Adam steps, lr 1% off", ours, torch32, ref)


def test_second_order_maml_step(rng):
    model = torch_mlp(SIZES, "tanh", seed=6)
    mlp = mlp_from_torch(model, dtype="float32")
    reference = widened(model, "tanh")
    sets = [tuple(data(rng, BATCH, d, scale=s) for d, s in ((8, 1.0), (3, 0.5), (8, 1.0), (3, 0.5))) for _ in range(5)]
    maml = metampc.Maml(mlp, inner_lr=1e-2, outer_lr=1e-3, threads=1)
    objective, grad = maml.meta_gradient(mlp.params, sets)
    assert grad.dtype == np.float32
    report = maml.meta_step_with_sets(mlp, sets)
    assert mlp.dtype == metampc.Dtype.FLOAT32 and mlp.params.dtype == np.float32
    mse = torch.nn.functional.mse_loss
    loss32, grad32 = torch_maml_step(model, sets, 1e-2, 1, 1e-3, True, mse)
    sets64 = [tuple(a.astype(np.float64) for a in s) for s in sets]
    loss64, grad64 = torch_maml_step(reference, sets64, 1e-2, 1, 1e-3, True, mse)
    params32, params64 = flat(model.parameters()).detach(), flat(reference.parameters()).detach()
    check_accuracy("meta-objective", np.array(objective), np.array(loss32), np.array(loss64))
    assert report.query_loss == objective
    check_accuracy("meta-gradient", grad, grad32, grad64)
    # The outer Adam's first step is theta - lr f(g), f(g) = g / (|g| + eps), in the same float32
    # operations as torch's: the stepped weights differ by their rounding (a few u |theta| and
    # u lr) plus lr |f(g) - f(g')| for the two meta-gradients.
    f = lambda g: np.asarray(g, np.float64) / (np.abs(np.asarray(g, np.float64)) + 1e-8)
    theta = np.abs(params32.numpy().astype(np.float64))
    allowed = 4 * U * theta + 4 * U * 1e-3 + 1e-3 * np.abs(f(grad) - f(grad32.numpy()))
    diff = np.abs(mlp.params.astype(np.float64) - params32.numpy())
    print(f"weights after the meta-step: max error {diff.max():.3e}, {np.max(diff / allowed):.2e} of the bound")
    assert np.all(diff <= allowed), f"stepped weights: {diff.max():.3e}"
    assert max_error(params64, params32) < 1e-5  # the float64 reference took the same step


# Typed errors: a float32 network takes and gives float32, and nothing mixes dtypes silently.


def test_float32_arrays_in_and_out():
    mlp = metampc.Mlp([3, 5, 2], dtype=metampc.Dtype.FLOAT32, seed=1)
    assert repr(mlp) == "Mlp([3, 5, 2], activation='relu', dtype='float32')"
    assert repr(mlp.astype("float64")) == "Mlp([3, 5, 2], activation='relu')"
    assert mlp.forward([[0.1, 0.2, 0.3]]).dtype == np.float32  # lists become float32
    assert all(v.dtype == np.float32 for v in mlp.state_dict().values())
    with pytest.raises(metampc.BadInputError, match="x: expected dtype float32, got float64"):
        mlp.forward(np.zeros((1, 3)))
    with pytest.raises(metampc.BadInputError, match="params: expected dtype float32, got float64"):
        mlp.set_params(np.zeros(mlp.num_params))
    double = metampc.Mlp([3, 5, 2], seed=1)
    with pytest.raises(metampc.BadInputError, match="x: expected dtype float64, got float32"):
        double.forward(np.zeros((1, 3), np.float32))
    # float64 -> float32 rounds to nearest, float32 -> float64 is exact.
    np.testing.assert_array_equal(mlp.params, double.params.astype(np.float32))
    np.testing.assert_array_equal(mlp.astype("float64").params, mlp.params.astype(np.float64))
    np.testing.assert_array_equal(double.astype("float32").params, mlp.params)
    with pytest.raises(metampc.ConfigurationError, match="dtype"):
        metampc.Mlp([3, 2], dtype="bfloat16")
    with pytest.raises(metampc.BadInputError, match="beyond float32's range"):
        metampc.Mlp.from_params([1, 1], np.array([1e300, 0.0])).astype("float32")


def test_dtype_survives_pickling_copying_and_files(tmp_path):
    import copy
    import pickle

    mlp = metampc.Mlp([3, 5, 2], dtype="float32", seed=2)
    for clone in (pickle.loads(pickle.dumps(mlp)), copy.copy(mlp), copy.deepcopy(mlp), mlp.copy()):
        assert clone.dtype == metampc.Dtype.FLOAT32
        np.testing.assert_array_equal(clone.params, mlp.params)
    assert pickle.loads(pickle.dumps(metampc.Dtype.FLOAT32)) == metampc.Dtype.FLOAT32
    path = tmp_path / "w.safetensors"
    mlp.save(path)
    assert metampc.Mlp.load(path).dtype == metampc.Dtype.FLOAT64  # the default, as before
    back = metampc.Mlp.load(path, dtype="float32")
    np.testing.assert_array_equal(back.params, mlp.params)
    double = metampc.Mlp([3, 5, 2], seed=2)
    double.load_weights(path)  # float32 weights widen exactly
    np.testing.assert_array_equal(double.params, mlp.params.astype(np.float64))
    assert metampc.Mlp.from_params([3, 5, 2], mlp.params, dtype="float32").dtype == metampc.Dtype.FLOAT32


def test_an_optimizer_keeps_the_dtype_of_its_first_step():
    single = metampc.Mlp([3, 5, 2], dtype="float32")
    double = metampc.Mlp([3, 5, 2])
    x, y = np.zeros((4, 3), np.float32), np.ones((4, 2), np.float32)
    for opt in (metampc.Adam(1e-2), metampc.Sgd(1e-2, momentum=0.9)):
        single.fit(opt, x, y, steps=2)
        with pytest.raises(metampc.BadInputError, match=r"state is float32, got a float64 network.*reset\(\)"):
            double.fit(opt, x.astype(np.float64), y.astype(np.float64), steps=1)
        with pytest.raises(metampc.BadInputError, match="state is float32, got a float64"):
            opt.step(np.zeros(3), np.ones(3))
        opt.reset()
        double.fit(opt, x.astype(np.float64), y.astype(np.float64), steps=1)
    adam = metampc.Adam(1e-2)
    assert adam.moments()[0].dtype == np.float64  # empty before the first step
    params = np.zeros(3, np.float32)
    adam.step(params, np.ones(3, np.float32))
    assert params.dtype == np.float32 and adam.moments()[0].dtype == np.float32 and adam.steps == 1
    with pytest.raises(metampc.BadInputError, match="grads: expected dtype float32, got float64"):
        adam.step(params, np.ones(3))


def test_maml_takes_the_dtype_of_its_network():
    single = metampc.Mlp([3, 5, 2], dtype="float32")
    maml = metampc.Maml(single, support_size=2, query_size=2, threads=1)
    sets = [tuple(np.zeros((4, d), np.float32) for d in (3, 2, 3, 2))]
    maml.meta_step_with_sets(single, sets)
    double = metampc.Mlp([3, 5, 2])
    sets64 = [tuple(a.astype(np.float64) for a in sets[0])]
    with pytest.raises(metampc.BadInputError, match=r"this Maml is float32, got a float64 network.*astype"):
        maml.meta_step_with_sets(double, sets64)
    with pytest.raises(metampc.BadInputError, match="this Maml is float32, got a float64"):
        maml.meta_step(double, [(sets64[0][0], sets64[0][1])])
    with pytest.raises(metampc.BadInputError, match="support_x: expected dtype float32, got float64"):
        maml.meta_step_with_sets(single, sets64)
    with pytest.raises(metampc.BadInputError, match="params: expected dtype float32, got float64"):
        maml.meta_gradient(double.params, sets)
    assert maml.meta_step(single, [(np.zeros((4, 3), np.float32), np.zeros((4, 2), np.float32))]).iteration == 2


def test_the_mpc_refuses_a_float32_network():
    single = metampc.Mlp([2, 8, 1], dtype="float32")
    message = r"expected a float64 Mlp .*got a float32 one: pass mlp.astype\(\"float64\"\)"
    with pytest.raises(metampc.BadInputError, match=message):
        metampc.ResidualDynamics(metampc.Dynamics.van_der_pol(), single)
    metampc.ResidualDynamics(metampc.Dynamics.van_der_pol(), single.astype("float64"))
    with pytest.raises(metampc.BadInputError, match=message):
        metampc.Adapter(metampc.Dynamics.van_der_pol(), single, 0.05)
    with pytest.raises(metampc.BadInputError, match=message):
        metampc.run_vanderpol(metampc.Mlp([2, 64, 64, 1], dtype="float32"))


def test_torch_interop_keeps_float32():
    model = torch_mlp([3, 7, 2], "tanh", seed=8)
    default = mlp_from_torch(model)
    assert default.dtype == metampc.Dtype.FLOAT64  # today's behaviour
    single = mlp_from_torch(model, dtype="float32")
    np.testing.assert_array_equal(single.params, flat(model.parameters()).detach().numpy())
    back = mlp_to_torch(single)
    assert next(back.parameters()).dtype == torch.float32
    for a, b in zip(back.parameters(), model.parameters()):
        assert torch.equal(a, b)
    assert next(mlp_to_torch(default).parameters()).dtype == torch.float64
    from metampc.interop import mlp_from_state_dict

    assert mlp_from_state_dict(model.state_dict(), "tanh", dtype=metampc.Dtype.FLOAT32).dtype == metampc.Dtype.FLOAT32
