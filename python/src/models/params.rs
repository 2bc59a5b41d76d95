//! `CartPoleParams` and `QuadrotorParams`: the physical parameters of the built-in models.

use metampc::dynamics::{CartPoleParams, QuadrotorParams};
use pyo3::prelude::*;

use crate::errors::dynamics_error;

py_settings! {
    /// Physical parameters of the cart-pole, for `Dynamics.cartpole` and the cart-pole plants.
    /// Unset arguments take the paper's true system; `CartPoleParams.nominal()` is the paper's
    /// nominal model (every parameter times 0.66). A value: read-only fields, `replace(**changes)`.
    ///
    /// Arguments:
    ///     cart_mass: Cart mass (kg), > 0. Default 1.0.
    ///     pole_mass: Pole mass (kg), > 0. Default 0.1.
    ///     half_length: Distance from the pivot to the pole's centre of mass (m), > 0. Default 0.5.
    ///     gravity: Gravitational acceleration (m/s^2), >= 0. Default 9.81.
    ///
    /// Raises:
    ///     ConfigurationError: If a parameter is out of its range or not finite.
    #[derive(Copy)]
    "CartPoleParams": PyCartPoleParams(CartPoleParams) {
        default: CartPoleParams::default(),
        validate: |s: &CartPoleParams| s.validate().map_err(dynamics_error),
        fields {
            /// Cart mass (kg).
            cart_mass: f64,
            /// Pole mass (kg).
            pole_mass: f64,
            /// Distance from the pivot to the pole's centre of mass (m).
            half_length: f64,
            /// Gravitational acceleration (m/s^2).
            gravity: f64,
        }
        repr(s) {
            let p = &s.inner;
            format!(
                "CartPoleParams(cart_mass={}, pole_mass={}, half_length={}, gravity={})",
                p.cart_mass, p.pole_mass, p.half_length, p.gravity
            )
        };
        /// The stub's types of the members (see `crate::stub`).
        #[classattr]
        fn _stub_types() -> Vec<(&'static str, &'static str)> {
            vec![
                ("nominal", "() -> CartPoleParams"),
            ]
        }
        /// The paper's nominal cart-pole: every parameter of the true system times 0.66.
        #[staticmethod]
        fn nominal() -> Self {
            Self { inner: CartPoleParams::nominal() }
        }
    }
}

py_settings! {
    /// Physical parameters of the planar quadrotor, for `Dynamics.quadrotor` and the quadrotor
    /// plants. Unset arguments take the paper's true system (a Crazyflie);
    /// `QuadrotorParams.nominal()` is the paper's nominal model (mass times 0.66, inertia times
    /// 0.8). A value: read-only fields, `replace(**changes)`.
    ///
    /// Arguments:
    ///     mass: Mass (kg), > 0. Default 0.027.
    ///     inertia: Pitch moment of inertia (kg m^2), > 0. Default 1.4e-5.
    ///     arm_length: Rotor-to-rotor distance (m), > 0; each thrust acts at `arm_length / sqrt(2)`.
    ///         Default 0.0397.
    ///     gravity: Gravitational acceleration (m/s^2). Default 9.81.
    ///     thrust_min: Lower thrust bound per rotor (N). Default 0.05632.
    ///     thrust_max: Upper thrust bound per rotor (N), >= `thrust_min`. Default 0.29668.
    ///
    /// Raises:
    ///     ConfigurationError: If a parameter is out of its range or not finite.
    #[derive(Copy)]
    "QuadrotorParams": PyQuadrotorParams(QuadrotorParams) {
        default: QuadrotorParams::default(),
        validate: |s: &QuadrotorParams| s.validate().map_err(dynamics_error),
        fields {
            /// Mass (kg).
            mass: f64,
            /// Pitch moment of inertia (kg m^2).
            inertia: f64,
            /// Rotor-to-rotor distance (m).
            arm_length: f64,
            /// Gravitational acceleration (m/s^2).
            gravity: f64,
            /// Lower thrust bound per rotor (N).
            thrust_min: f64,
            /// Upper thrust bound per rotor (N).
            thrust_max: f64,
        }
        repr(s) {
            let p = &s.inner;
            format!(
                "QuadrotorParams(mass={}, inertia={:e}, arm_length={}, gravity={}, thrust_min={}, thrust_max={})",
                p.mass, p.inertia, p.arm_length, p.gravity, p.thrust_min, p.thrust_max
            )
        };
        /// The stub's types of the members (see `crate::stub`).
        #[classattr]
        fn _stub_types() -> Vec<(&'static str, &'static str)> {
            vec![
                ("nominal", "() -> QuadrotorParams"),
            ]
        }
        /// The paper's nominal quadrotor: mass times 0.66, inertia times 0.8.
        #[staticmethod]
        fn nominal() -> Self {
            Self { inner: QuadrotorParams::nominal() }
        }
    }
}
