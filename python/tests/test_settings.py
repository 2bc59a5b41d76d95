"""Every settings class is a value: its fields are read-only, and `replace(**changes)` returns a
copy with some fields changed, checked by the constructor (one rule, stated in the README)."""

import copy

import pytest

import metampc

SETTINGS = [
    (metampc.ClarabelSettings, {"equilibrate": True}, None),
    (metampc.QpSettings, {"tolerance": 1e-8, "clarabel": metampc.ClarabelSettings(equilibrate=True)}, {"tolerance": -1.0}),
    (metampc.RtiSettings, {"sqp_max_iterations": 3, "warm_start": metampc.WarmStart.KEEP}, {"sqp_tolerance": 0.0}),
    (metampc.AdamConfig, {"lr": 5e-4, "betas": (0.8, 0.99)}, {"eps": 0.0}),
    (metampc.AdapterConfig, {"epochs": 3, "mode": metampc.UpdateMode.BACKGROUND}, {"batch_size": 0}),
    (metampc.PlantSettings, {"substeps": 2, "noise_std": [0.1, 0.0]}, None),
    (metampc.CartPoleParams, {"pole_mass": 0.2, "gravity": 9.8}, {"half_length": 0.0}),
    (metampc.QuadrotorParams, {"mass": 0.03, "thrust_max": 0.3}, {"thrust_min": 1.0}),
]


def test_each_physical_default_has_one_home():
    """The models and plants take the params classes, whose defaults are the Rust ones."""
    cart, quad = metampc.CartPoleParams(), metampc.QuadrotorParams()
    assert (cart.cart_mass, cart.pole_mass, cart.half_length, cart.gravity) == (1.0, 0.1, 0.5, 9.81)
    assert quad.mass == 0.027 and quad.thrust_max == 0.29668
    assert metampc.CartPoleParams.nominal().pole_mass == pytest.approx(0.066)
    x, u = [0.1, 0.0, 0.2, 0.0], [0.5]
    default, explicit = metampc.Dynamics.cartpole(), metampc.Dynamics.cartpole(cart)
    assert list(default(x, u)) == list(explicit(x, u))
    heavier = metampc.Dynamics.cartpole(cart.replace(pole_mass=0.2))
    assert list(heavier(x, u)) != list(default(x, u))
    plant = metampc.Plant.rapier_quadrotor(params=quad.replace(mass=0.03))
    assert plant.state_dim == 6
    with pytest.raises(TypeError):
        metampc.Plant.rapier_cartpole(pole_mass=0.2)
    with pytest.raises(metampc.ConfigurationError):
        metampc.CartPoleParams(cart_mass=-1.0)


@pytest.mark.parametrize("cls,changes,bad", SETTINGS, ids=lambda v: getattr(v, "__name__", ""))
def test_settings_are_values_changed_by_replace(cls, changes, bad):
    default = cls()
    changed = default.replace(**changes)
    assert type(changed) is cls
    for name, value in changes.items():
        assert getattr(changed, name) == value, name
        with pytest.raises(AttributeError):
            setattr(default, name, value)
    # The other fields are the original's, and the original is untouched.
    assert repr(changed.replace(**{n: getattr(default, n) for n in changes})) == repr(default)
    assert repr(default) == repr(cls())
    assert repr(default.replace()) == repr(default)
    with pytest.raises(TypeError, match="not a field"):
        default.replace(tolerence=1.0)
    if bad is not None:
        with pytest.raises(metampc.ConfigurationError):
            default.replace(**bad)


def test_nested_settings_are_replaced_whole():
    rti = metampc.RtiSettings()
    tighter = rti.replace(qp=rti.qp.replace(tolerance=1e-8))
    assert tighter.qp.tolerance == 1e-8
    assert rti.qp.tolerance == metampc.QpSettings.real_time().tolerance


def test_trials_and_distributions_compare_and_hash_by_value():
    """Like the settings classes: equal values are equal and hash alike (they compared by identity)."""
    box = metampc.InitialStateDistribution([0.0, -1.0], [1.0, 1.0])
    same = metampc.InitialStateDistribution([0.0, -1.0], [1.0, 1.0])
    assert box == same and hash(box) == hash(same)
    assert box != metampc.InitialStateDistribution([0.0, -1.0], [1.0, 2.0])
    assert metampc.InitialStateDistribution.cartpole_stabilization() == metampc.InitialStateDistribution.cartpole_stabilization()
    assert metampc.Trial(3) == metampc.Trial(3) != metampc.Trial(4)
    assert len({metampc.Trial(3), metampc.Trial(3), metampc.Trial(4)}) == 2
    assert copy.deepcopy(box) == box and copy.copy(metampc.Trial(2**63 + 5)) == metampc.Trial(2**63 + 5)
