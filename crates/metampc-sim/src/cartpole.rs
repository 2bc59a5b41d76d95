//! The cart-pole in rapier2d-f64.
//!
//! A fixed ground body, the cart on a prismatic joint along `x`, and the pole (a uniform rod of
//! half length `l`: mass `m_p`, inertia `m_p (2 l)^2 / 12` about its centre) on a revolute joint
//! at the cart's centre, all as ONE multibody: the joints are exact in reduced coordinates, so
//! nothing drifts apart, and rapier's default joint damping (0.1 on angular joints) is set to
//! zero. The bodies have no colliders: nothing touches.
//!
//! State `[p, p', th, th']` with `th` unwrapped and measured from upright, positive when the pole
//! leans toward `+x` (the convention of the nominal model in docs/protocol.md (systems)): rapier's
//! counter-clockwise joint angle is `-th`. The force acts on the cart along `+x`. Optional
//! viscous cart friction (`-c p'` on the cart) and pole damping (`-d th'` on the joint), both off
//! by default.

use metampc_core::InvalidSetting;
use metampc_dynamics::CartPoleParams;
use rapier2d_f64::prelude::*;

use crate::error::{Result, SimError};
use crate::plant::{Plant, PlantCore, PlantSettings, StepOutcome, delegate_core};

/// Configuration of the rapier cart-pole.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CartPoleConfig {
    /// Masses, half length and gravity.
    pub params: CartPoleParams,
    /// Largest force magnitude on the cart (N); the paper's is 10.
    pub force_limit: f64,
    /// Viscous friction coefficient of the cart (N s / m); 0 is frictionless.
    pub cart_friction: f64,
    /// Viscous damping of the pole's joint (N m s / rad); 0 is undamped.
    pub pole_damping: f64,
}

impl Default for CartPoleConfig {
    /// The paper's true system, force limit 10 N, frictionless.
    fn default() -> Self {
        Self { params: CartPoleParams::default(), force_limit: 10.0, cart_friction: 0.0, pole_damping: 0.0 }
    }
}

impl CartPoleConfig {
    pub(crate) fn validate(&self) -> Result<()> {
        self.params.validate()?;
        if !(self.force_limit > 0.0 && self.force_limit.is_finite()) {
            return Err(SimError::from(InvalidSetting::new(
                "force_limit",
                format!("{} must be positive and finite", self.force_limit),
            )));
        }
        for (name, v) in [("cart_friction", self.cart_friction), ("pole_damping", self.pole_damping)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SimError::from(InvalidSetting::new(name, format!("{v} must be finite and >= 0"))));
            }
        }
        Ok(())
    }
}

/// Mechanical energy of the cart-pole at state `x` (kinetic plus potential, zero potential at
/// the pivot height): `1/2 m_c p'^2 + 1/2 m_p |v_c|^2 + 1/2 I th'^2 + m_p g l cos th`.
pub fn cartpole_energy(params: &CartPoleParams, x: &[f64]) -> f64 {
    let CartPoleParams { cart_mass, pole_mass, half_length: l, gravity } = *params;
    let (s, c) = x[2].sin_cos();
    let (vx, vy) = (x[1] + l * c * x[3], -l * s * x[3]);
    let inertia = pole_mass * (2.0 * l) * (2.0 * l) / 12.0;
    0.5 * cart_mass * x[1] * x[1]
        + 0.5 * pole_mass * (vx * vx + vy * vy)
        + 0.5 * inertia * x[3] * x[3]
        + pole_mass * gravity * l * c
}

/// The cart-pole plant on rapier2d-f64 (see the module docs).
pub struct RapierCartPole {
    config: CartPoleConfig,
    core: PlantCore,
    world: PhysicsWorld,
    cart: RigidBodyHandle,
    pole: RigidBodyHandle,
    joint: MultibodyJointHandle,
}

impl RapierCartPole {
    /// A plant with `config` and `settings`, at rest upright at the origin.
    pub fn new(config: CartPoleConfig, settings: PlantSettings) -> Result<Self> {
        config.validate()?;
        let f = config.force_limit;
        let core = PlantCore::new(settings, 4, vec![-f], vec![f])?;
        let (world, cart, pole, joint) = Self::build_world(&config, core.settings.physics_step())?;
        let mut plant = Self { config, core, world, cart, pole, joint };
        plant.reset(&[0.0; 4])?;
        Ok(plant)
    }

    /// A fresh rapier world with the cart on its prismatic joint and the pole on its revolute
    /// joint, upright at the origin, joint damping zeroed (then the pole's set).
    fn build_world(
        config: &CartPoleConfig,
        physics_step: f64,
    ) -> Result<(PhysicsWorld, RigidBodyHandle, RigidBodyHandle, MultibodyJointHandle)> {
        let CartPoleParams { cart_mass, pole_mass, half_length: l, gravity } = config.params;
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, -gravity);
        world.integration_parameters.dt = physics_step;
        world.integration_parameters.num_solver_iterations = 1;
        let ground = world.insert_body(RigidBodyBuilder::fixed());
        // The cart's rotation is locked by the prismatic joint; its inertia only needs to be
        // positive.
        let cart = world.insert_body(
            RigidBodyBuilder::dynamic()
                .additional_mass_properties(MassProperties::new(Vector::ZERO, cart_mass, cart_mass))
                .can_sleep(false),
        );
        let pole = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, l))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    pole_mass,
                    pole_mass * (2.0 * l) * (2.0 * l) / 12.0,
                ))
                .can_sleep(false),
        );
        world.insert_multibody_joint(ground, cart, PrismaticJointBuilder::new(Vector::X));
        let joint = world
            .insert_multibody_joint(
                cart,
                pole,
                RevoluteJointBuilder::new().local_anchor1(Vector::ZERO).local_anchor2(Vector::new(0.0, -l)),
            )
            .ok_or_else(|| SimError::from(InvalidSetting::new("multibody", "rapier refused the pole joint")))?;
        let (multibody, _) = world
            .multibody_joints
            .get_mut(joint)
            .ok_or_else(|| SimError::from(InvalidSetting::new("multibody", "the pole joint is gone")))?;
        let damping = multibody.damping_mut();
        damping.fill(0.0);
        damping[1] = config.pole_damping;
        Ok((world, cart, pole, joint))
    }

    /// The configuration.
    pub fn config(&self) -> &CartPoleConfig {
        &self.config
    }

    fn multibody_mut(&mut self) -> Result<(&mut Multibody, usize)> {
        self.world
            .multibody_joints
            .get_mut(self.joint)
            .ok_or_else(|| SimError::from(InvalidSetting::new("multibody", "the pole joint is gone")))
    }

    /// Reads `[p, p', th, th']` from the multibody's generalized coordinates and velocities.
    fn read_state(&mut self) -> Result<()> {
        let cart_link = self.world.multibody_joints.rigid_body_link(self.cart).copied();
        let (multibody, pole_link) = self.multibody_mut()?;
        let cart_link = cart_link.map(|l| l.id).unwrap_or(1);
        let p = multibody.link(cart_link).map_or(f64::NAN, |l| l.joint.coords()[0]);
        let phi = multibody.link(pole_link).map_or(f64::NAN, |l| l.joint.coords()[2]);
        let v = multibody.generalized_velocity();
        let (pdot, omega) = (v[0], v[1]);
        self.core.state.copy_from_slice(&[p, pdot, -phi, -omega]);
        Ok(())
    }

    /// The pole's world pose against the joint's: the largest distance between the pivot as
    /// seen from the cart and from the pole (exactly zero for reduced coordinates, up to
    /// rounding).
    pub fn joint_violation(&self) -> f64 {
        let l = self.config.params.half_length;
        let (cart, pole) = (&self.world.bodies[self.cart], &self.world.bodies[self.pole]);
        let pivot_from_pole = pole.position() * Vector::new(0.0, -l);
        let pivot_from_cart = cart.translation();
        let cart_off_axis = cart.translation().y.abs().max(cart.rotation().angle().abs());
        (pivot_from_pole - pivot_from_cart).length().max(cart_off_axis)
    }
}

impl Plant for RapierCartPole {
    fn state_dim(&self) -> usize {
        4
    }
    fn input_dim(&self) -> usize {
        1
    }

    fn reset(&mut self, x0: &[f64]) -> Result<()> {
        self.core.start(x0)?;
        // A fresh world, so that an episode does not depend on the ones before it, to the bit
        // (rapier adds displacements to the current coordinates, which rounds differently
        // from different starting points).
        (self.world, self.cart, self.pole, self.joint) =
            Self::build_world(&self.config, self.core.settings.physics_step())?;
        let (p, pdot, th, thdot) = (x0[0], x0[1], x0[2], x0[3]);
        let cart_link = self.world.multibody_joints.rigid_body_link(self.cart).map(|l| l.id).unwrap_or(1);
        let world = &mut self.world;
        let (multibody, pole_link) = world
            .multibody_joints
            .get_mut(self.joint)
            .ok_or_else(|| SimError::from(InvalidSetting::new("multibody", "the pole joint is gone")))?;
        // Until its first step rapier gives the fixed root a free joint; forward kinematics
        // settles the root type so that the generalized coordinates are the two joints'.
        multibody.forward_kinematics(&world.bodies, true);
        let current = [
            multibody.link(cart_link).map_or(0.0, |l| l.joint.coords()[0]),
            multibody.link(pole_link).map_or(0.0, |l| l.joint.coords()[2]),
        ];
        multibody.apply_displacements(&[p - current[0], -th - current[1]]);
        let mut v = multibody.generalized_velocity_mut();
        v[0] = pdot;
        v[1] = -thdot;
        multibody.forward_kinematics(&world.bodies, false);
        multibody.update_rigid_bodies(&mut world.bodies, false);
        for handle in [self.cart, self.pole] {
            world.bodies[handle].reset_forces(true);
        }
        self.read_state()
    }

    fn step(&mut self, u: &[f64]) -> Result<StepOutcome> {
        let saturated = self.core.take_input(u)?;
        let force = self.core.input[0];
        for _ in 0..self.core.settings.substeps {
            let friction = -self.config.cart_friction * self.core.state[1];
            let cart = &mut self.world.bodies[self.cart];
            cart.reset_forces(false);
            cart.add_force(Vector::new(force + friction, 0.0), true);
            self.world.step();
            self.read_state()?;
        }
        Ok(self.core.finish_step(saturated))
    }

    delegate_core!();
}
