//! The nominal models of the paper (docs/protocol.md (systems)), every physical parameter settable, with
//! analytic Jacobians.
//!
//! **Van der Pol** (`x = [x1, x2]`, optional input `u` added to the acceleration):
//! `x1' = x2`, `x2' = mu (1 - x1^2) x2 - x1 + u`.
//!
//! **Cart-pole** (`x = [p, p', th, th']`, `u = [F]`, `th` from upright, frictionless, uniform pole
//! of half length `l`), with `M = m_c + m_p`, `s = sin th`, `c = cos th`, `w = th'`:
//! `th'' = (g s + c (-F - m_p l w^2 s) / M) / (l (4/3 - m_p c^2 / M))`,
//! `p'' = (F + m_p l (w^2 s - th'' c)) / M`.
//!
//! **2D quadrotor** (`x = [x, x', z, z', th, th']`, `u = [T1, T2]`), thrusts along the body's up
//! axis `(sin th, cos th)` at `d = L / sqrt(2)` from the centre (the X configuration):
//! `x'' = sin th (T1 + T2) / m`, `z'' = cos th (T1 + T2) / m - g`, `th'' = (T2 - T1) d / I_yy`.

use metampc_core::InvalidSetting;

use crate::dynamics::{Dynamics, MechanicalSystem};
use crate::error::{Result, check_finite_param, check_len, check_positive};

/// Standard gravity (m/s^2).
pub const GRAVITY: f64 = 9.81;

fn check_io(x: &[f64], u: &[f64], xdot: &[f64], n: usize, m: usize) -> Result<()> {
    check_len("x", x, n)?;
    check_len("u", u, m)?;
    check_len("xdot", xdot, n)
}

fn check_jac(dfdx: &[f64], dfdu: &[f64], n: usize, m: usize) -> Result<()> {
    check_len("dfdx", dfdx, n * n)?;
    check_len("dfdu", dfdu, n * m)
}

/// Parameters of the Van der Pol oscillator.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct VanDerPolParams {
    /// Damping coefficient (any finite value).
    pub mu: f64,
    /// Whether an input `u` is added to the acceleration row (input dimension 1 instead of 0).
    pub with_input: bool,
}

impl Default for VanDerPolParams {
    /// The paper's true system, `mu = 0.2`, without input.
    fn default() -> Self {
        Self { mu: 0.2, with_input: false }
    }
}

/// The Van der Pol oscillator.
#[derive(Clone, Debug)]
pub struct VanDerPol {
    params: VanDerPolParams,
}

impl VanDerPol {
    /// A model with `params` (validated).
    pub fn new(params: VanDerPolParams) -> Result<Self> {
        check_finite_param("mu", params.mu)?;
        Ok(Self { params })
    }
    /// The parameters.
    pub fn params(&self) -> &VanDerPolParams {
        &self.params
    }
}

impl Dynamics for VanDerPol {
    fn state_dim(&self) -> usize {
        2
    }
    fn input_dim(&self) -> usize {
        usize::from(self.params.with_input)
    }
    fn eval(&mut self, x: &[f64], u: &[f64], xdot: &mut [f64]) -> Result<()> {
        check_io(x, u, xdot, 2, self.input_dim())?;
        let mu = self.params.mu;
        xdot[0] = x[1];
        xdot[1] = mu * (1.0 - x[0] * x[0]) * x[1] - x[0] + u.first().copied().unwrap_or(0.0);
        Ok(())
    }
    fn eval_with_jacobians(
        &mut self,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut [f64],
        dfdu: &mut [f64],
    ) -> Result<()> {
        self.eval(x, u, xdot)?;
        check_jac(dfdx, dfdu, 2, self.input_dim())?;
        let mu = self.params.mu;
        dfdx.copy_from_slice(&[0.0, 1.0, -2.0 * mu * x[0] * x[1] - 1.0, mu * (1.0 - x[0] * x[0])]);
        if self.params.with_input {
            dfdu.copy_from_slice(&[0.0, 1.0]);
        }
        Ok(())
    }
}

impl MechanicalSystem for VanDerPol {
    fn velocity_rows(&self) -> &[usize] {
        &[1]
    }
}

/// Parameters of the cart-pole.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CartPoleParams {
    /// Cart mass `m_c` (kg).
    pub cart_mass: f64,
    /// Pole mass `m_p` (kg).
    pub pole_mass: f64,
    /// Half length of the pole `l` (m): the distance from the pivot to its centre of mass.
    pub half_length: f64,
    /// Gravity `g` (m/s^2).
    pub gravity: f64,
}

impl Default for CartPoleParams {
    /// The paper's true system: `m_c = 1.0`, `m_p = 0.1`, `l = 0.5`.
    fn default() -> Self {
        Self { cart_mass: 1.0, pole_mass: 0.1, half_length: 0.5, gravity: GRAVITY }
    }
}

impl CartPoleParams {
    /// Every mass and length multiplied by `ratio` (the paper's task families).
    pub fn scaled(&self, ratio: f64) -> Self {
        Self {
            cart_mass: self.cart_mass * ratio,
            pole_mass: self.pole_mass * ratio,
            half_length: self.half_length * ratio,
            gravity: self.gravity,
        }
    }
    /// The paper's nominal model: the true parameters times 0.66.
    pub fn nominal() -> Self {
        Self::default().scaled(0.66)
    }
    /// Checks that masses and length are positive and gravity finite and non-negative.
    pub fn validate(&self) -> Result<()> {
        check_positive("cart_mass", self.cart_mass)?;
        check_positive("pole_mass", self.pole_mass)?;
        check_positive("half_length", self.half_length)?;
        if !(self.gravity.is_finite() && self.gravity >= 0.0) {
            return Err(InvalidSetting::value("gravity", self.gravity, "must be finite and >= 0").into());
        }
        Ok(())
    }
}

/// The frictionless cart-pole with a uniform pole.
#[derive(Clone, Debug)]
pub struct CartPole {
    params: CartPoleParams,
}

impl CartPole {
    /// A model with `params` (validated).
    pub fn new(params: CartPoleParams) -> Result<Self> {
        params.validate()?;
        Ok(Self { params })
    }
    /// The parameters.
    pub fn params(&self) -> &CartPoleParams {
        &self.params
    }

    /// `(p'', th'')` and, when asked, their partials with respect to `(th, th', F)`.
    fn accelerations(&self, x: &[f64], force: f64) -> ([f64; 2], [[f64; 3]; 2]) {
        let CartPoleParams { cart_mass, pole_mass, half_length: l, gravity: g } = self.params;
        let total = cart_mass + pole_mass;
        let ml = pole_mass * l;
        let (s, c) = x[2].sin_cos();
        let w = x[3];
        let num = g * s - c * force / total - ml * w * w * s * c / total;
        let den = l * (4.0 / 3.0 - pole_mass * c * c / total);
        let thdd = num / den;
        let pdd = (force + ml * (w * w * s - thdd * c)) / total;
        let dnum = [
            g * c + s * force / total - ml * w * w * (c * c - s * s) / total,
            -2.0 * ml * w * s * c / total,
            -c / total,
        ];
        let dden_dth = l * 2.0 * pole_mass * c * s / total;
        let dthdd = [(dnum[0] * den - num * dden_dth) / (den * den), dnum[1] / den, dnum[2] / den];
        let dpdd = [
            (ml * w * w * c - ml * (dthdd[0] * c - thdd * s)) / total,
            (2.0 * ml * w * s - ml * c * dthdd[1]) / total,
            (1.0 - ml * c * dthdd[2]) / total,
        ];
        ([pdd, thdd], [dpdd, dthdd])
    }
}

impl Dynamics for CartPole {
    fn state_dim(&self) -> usize {
        4
    }
    fn input_dim(&self) -> usize {
        1
    }
    fn eval(&mut self, x: &[f64], u: &[f64], xdot: &mut [f64]) -> Result<()> {
        check_io(x, u, xdot, 4, 1)?;
        let ([pdd, thdd], _) = self.accelerations(x, u[0]);
        xdot.copy_from_slice(&[x[1], pdd, x[3], thdd]);
        Ok(())
    }
    fn eval_with_jacobians(
        &mut self,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut [f64],
        dfdu: &mut [f64],
    ) -> Result<()> {
        check_io(x, u, xdot, 4, 1)?;
        check_jac(dfdx, dfdu, 4, 1)?;
        let ([pdd, thdd], [dp, dth]) = self.accelerations(x, u[0]);
        xdot.copy_from_slice(&[x[1], pdd, x[3], thdd]);
        #[rustfmt::skip]
        dfdx.copy_from_slice(&[
            0.0, 1.0, 0.0, 0.0,
            0.0, 0.0, dp[0], dp[1],
            0.0, 0.0, 0.0, 1.0,
            0.0, 0.0, dth[0], dth[1],
        ]);
        dfdu.copy_from_slice(&[0.0, dp[2], 0.0, dth[2]]);
        Ok(())
    }
}

impl MechanicalSystem for CartPole {
    fn velocity_rows(&self) -> &[usize] {
        &[1, 3]
    }
}

/// Parameters of the 2D quadrotor.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct QuadrotorParams {
    /// Mass `m` (kg).
    pub mass: f64,
    /// Moment of inertia about the out-of-plane axis `I_yy` (kg m^2).
    pub inertia: f64,
    /// Arm length `L` (m); the thrusts act at `L / sqrt(2)` from the centre.
    pub arm_length: f64,
    /// Gravity `g` (m/s^2).
    pub gravity: f64,
    /// Smallest thrust of one rotor (N).
    pub thrust_min: f64,
    /// Largest thrust of one rotor (N).
    pub thrust_max: f64,
}

impl Default for QuadrotorParams {
    /// The paper's true system (Crazyflie-like): `m = 0.027`, `I_yy = 1.4e-5`, `L = 0.0397`,
    /// thrusts in `[0.05632, 0.29668]` N.
    fn default() -> Self {
        Self {
            mass: 0.027,
            inertia: 1.4e-5,
            arm_length: 0.0397,
            gravity: GRAVITY,
            thrust_min: 0.05632,
            thrust_max: 0.29668,
        }
    }
}

impl QuadrotorParams {
    /// Mass and inertia scaled separately (the paper's task grid).
    pub fn scaled(&self, mass_ratio: f64, inertia_ratio: f64) -> Self {
        Self { mass: self.mass * mass_ratio, inertia: self.inertia * inertia_ratio, ..*self }
    }
    /// The paper's nominal model: mass times 0.66, inertia times 0.8.
    pub fn nominal() -> Self {
        Self::default().scaled(0.66, 0.8)
    }
    /// Lever arm of each thrust about the centre, `L / sqrt(2)`.
    pub fn lever_arm(&self) -> f64 {
        self.arm_length / std::f64::consts::SQRT_2
    }
    /// Thrust of each rotor that holds the quadrotor at rest, `m g / 2`.
    pub fn hover_thrust(&self) -> f64 {
        0.5 * self.mass * self.gravity
    }
    /// Checks every parameter.
    pub fn validate(&self) -> Result<()> {
        check_positive("mass", self.mass)?;
        check_positive("inertia", self.inertia)?;
        check_positive("arm_length", self.arm_length)?;
        check_finite_param("gravity", self.gravity)?;
        check_finite_param("thrust_min", self.thrust_min)?;
        check_finite_param("thrust_max", self.thrust_max)?;
        if self.thrust_min > self.thrust_max {
            return Err(InvalidSetting::value("thrust_min", self.thrust_min, "must not exceed thrust_max").into());
        }
        Ok(())
    }
}

/// The planar quadrotor.
#[derive(Clone, Debug)]
pub struct Quadrotor {
    params: QuadrotorParams,
}

impl Quadrotor {
    /// A model with `params` (validated).
    pub fn new(params: QuadrotorParams) -> Result<Self> {
        params.validate()?;
        Ok(Self { params })
    }
    /// The parameters.
    pub fn params(&self) -> &QuadrotorParams {
        &self.params
    }
}

impl Dynamics for Quadrotor {
    fn state_dim(&self) -> usize {
        6
    }
    fn input_dim(&self) -> usize {
        2
    }
    fn eval(&mut self, x: &[f64], u: &[f64], xdot: &mut [f64]) -> Result<()> {
        check_io(x, u, xdot, 6, 2)?;
        let QuadrotorParams { mass, inertia, gravity, .. } = self.params;
        let (s, c) = x[4].sin_cos();
        let thrust = u[0] + u[1];
        let d = self.params.lever_arm();
        xdot.copy_from_slice(&[
            x[1],
            s * thrust / mass,
            x[3],
            c * thrust / mass - gravity,
            x[5],
            (u[1] - u[0]) * d / inertia,
        ]);
        Ok(())
    }
    fn eval_with_jacobians(
        &mut self,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut [f64],
        dfdu: &mut [f64],
    ) -> Result<()> {
        self.eval(x, u, xdot)?;
        check_jac(dfdx, dfdu, 6, 2)?;
        let QuadrotorParams { mass, inertia, .. } = self.params;
        let (s, c) = x[4].sin_cos();
        let thrust = u[0] + u[1];
        let k = self.params.lever_arm() / inertia;
        dfdx.fill(0.0);
        dfdx[1] = 1.0;
        dfdx[6 + 4] = c * thrust / mass;
        dfdx[2 * 6 + 3] = 1.0;
        dfdx[3 * 6 + 4] = -s * thrust / mass;
        dfdx[4 * 6 + 5] = 1.0;
        #[rustfmt::skip]
        dfdu.copy_from_slice(&[
            0.0, 0.0,
            s / mass, s / mass,
            0.0, 0.0,
            c / mass, c / mass,
            0.0, 0.0,
            -k, k,
        ]);
        Ok(())
    }
}

impl MechanicalSystem for Quadrotor {
    fn velocity_rows(&self) -> &[usize] {
        &[1, 3, 5]
    }
}
