//! The planar quadrotor in rapier2d-f64.
//!
//! One rigid body of mass `m` and inertia `I_yy` (no collider), gravity along `-z`, and two
//! thrusts along the body's up axis applied at `-+ d` (`d = L / sqrt(2)`) from the centre along
//! the body's lateral axis. User forces persist in rapier until reset, so they are reset and
//! re-applied every physics substep. Thrusts are saturated to `[thrust_min, thrust_max]`.
//!
//! State `[x, x', z, z', th, th']` in the convention of docs/protocol.md: rapier's `y` is `z`, and `th` turns
//! the up axis from `+z` toward `+x` (`(sin th, cos th)`), which is rapier's clockwise
//! direction, so rapier's angle is `-th`. `T2 > T1` accelerates `th` positively, so `T1` acts at
//! body `+d` and `T2` at body `-d` (with `th = -phi`, `th'' = (T2 - T1) d / I_yy`).

use metampc_dynamics::QuadrotorParams;
use rapier2d_f64::prelude::*;

use crate::error::Result;
use crate::plant::{Plant, PlantCore, PlantSettings, StepOutcome, delegate_core};

/// The quadrotor plant on rapier2d-f64 (see the module docs).
pub struct RapierQuadrotor {
    params: QuadrotorParams,
    core: PlantCore,
    world: PhysicsWorld,
    body: RigidBodyHandle,
}

impl RapierQuadrotor {
    /// A plant with `params` and `settings`, at rest at the origin.
    pub fn new(params: QuadrotorParams, settings: PlantSettings) -> Result<Self> {
        params.validate()?;
        let core = PlantCore::new(settings, 6, vec![params.thrust_min; 2], vec![params.thrust_max; 2])?;
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, -params.gravity);
        world.integration_parameters.dt = core.settings.physics_step();
        world.integration_parameters.num_solver_iterations = 1;
        let body = world.insert_body(
            RigidBodyBuilder::dynamic()
                .additional_mass_properties(MassProperties::new(Vector::ZERO, params.mass, params.inertia))
                .can_sleep(false),
        );
        let mut plant = Self { params, core, world, body };
        plant.reset(&[0.0; 6])?;
        Ok(plant)
    }

    /// The physical parameters.
    pub fn params(&self) -> &QuadrotorParams {
        &self.params
    }

    /// Reads the state; rapier's angle lives in `(-pi, pi]`, so `th` is unwrapped by adding the
    /// wrapped change since the last read.
    fn read_state(&mut self) {
        let b = &self.world.bodies[self.body];
        let (t, v) = (b.translation(), b.linvel());
        let previous = self.core.state[4];
        let delta = -b.rotation().angle() - previous;
        let th = previous + (delta + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        self.core.state.copy_from_slice(&[t.x, v.x, t.y, v.y, th, -b.angvel()]);
    }
}

impl Plant for RapierQuadrotor {
    fn state_dim(&self) -> usize {
        6
    }
    fn input_dim(&self) -> usize {
        2
    }

    fn reset(&mut self, x0: &[f64]) -> Result<()> {
        self.core.start(x0)?;
        let b = &mut self.world.bodies[self.body];
        b.set_position(Pose::new(Vector::new(x0[0], x0[2]), -x0[4]), true);
        b.set_linvel(Vector::new(x0[1], x0[3]), true);
        b.set_angvel(-x0[5], true);
        b.reset_forces(true);
        b.reset_torques(true);
        // The state already holds x0, so unwrapping continues from th0.
        self.read_state();
        Ok(())
    }

    fn step(&mut self, u: &[f64]) -> Result<StepOutcome> {
        let saturated = self.core.take_input(u)?;
        let (t1, t2) = (self.core.input[0], self.core.input[1]);
        let d = self.params.lever_arm();
        for _ in 0..self.core.settings.substeps {
            let b = &mut self.world.bodies[self.body];
            b.reset_forces(false);
            b.reset_torques(false);
            let pose = *b.position();
            let up = pose.rotation * Vector::Y;
            b.add_force_at_point(up * t1, pose * Vector::new(d, 0.0), true);
            b.add_force_at_point(up * t2, pose * Vector::new(-d, 0.0), true);
            self.world.step();
            self.read_state();
        }
        Ok(self.core.finish_step(saturated))
    }

    delegate_core!();
}
