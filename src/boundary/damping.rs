//! Inflow and outflow for a body in a stream: a domain periodic along the stream with a
//! damping zone that restores the uniform stream before the fluid re-enters upstream.
//!
//! Why not buffer zones (particles created at an inlet, removed at an outlet): an outlet is
//! an open boundary whose pressure condition the explicit PPE would need as a Dirichlet row
//! (a free surface, here), the particle store would have to grow and shrink in the middle of
//! its ranges, and every per-particle array of the schemes would follow. A periodic domain
//! keeps the particle count, the mass and the closed PPE (mean pressure pinned) exactly; the
//! cost is a zone of the domain given over to the damping, and the wake must be damped there
//! so that it does not come round to the body again.
//!
//! In the zone `from ≤ x_a < to` along axis `a` the velocity relaxes towards the stream `U`
//! over the time scale `τ / s(x)`:
//!
//! `u ← U + (u − U) exp(−s(x) Δt / τ)`,  `s(x) = sin²(π/2 · (x_a − from)/(to − from))`,
//!
//! `s` rising smoothly from 0 at the zone's start to 1 at its end, so the damping itself
//! sends back no pressure wave from a sharp edge. Outside the zone nothing changes.

use crate::domain::Vector;
use crate::parallel::InOrder;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

/// The damping zone as a scene declares it (`[damping_zone]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DampingZoneSpec {
    /// The stream velocity `U` the zone restores [m/s].
    pub velocity: Vec<f64>,
    /// The stream axis (periodic), default 0.
    #[serde(default)]
    pub axis: usize,
    /// Start of the zone along the axis [m].
    pub from: f64,
    /// End of the zone along the axis [m] (usually the domain's max face, the periodic seam).
    pub to: f64,
    /// Relaxation time τ at full strength [s].
    pub relaxation_time: f64,
}

impl DampingZoneSpec {
    /// The zone in `D` dimensions.
    pub fn zone<const D: usize>(&self) -> DampingZone<D> {
        DampingZone {
            velocity: Vector::<D>::from_iterator(self.velocity.iter().copied()),
            axis: self.axis,
            from: self.from,
            to: self.to,
            relaxation_time: self.relaxation_time,
        }
    }
}

/// A damping zone that relaxes the velocity to a uniform stream (see the module).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingZone<const D: usize> {
    /// `U` [m/s].
    pub velocity: Vector<D>,
    pub axis: usize,
    /// Zone `[from, to)` along `axis` [m].
    pub from: f64,
    pub to: f64,
    /// τ [s].
    pub relaxation_time: f64,
}

impl<const D: usize> DampingZone<D> {
    /// The strength `s(x) ∈ [0, 1]` at `x`.
    #[inline]
    pub fn strength(&self, x: &Vector<D>) -> f64 {
        let c = x[self.axis];
        if c < self.from || c >= self.to {
            return 0.0;
        }
        let s = (FRAC_PI_2 * (c - self.from) / (self.to - self.from)).sin();
        s * s
    }

    /// Relaxes `velocity` at `position` over one step `dt` [s]; returns the momentum the zone
    /// added, `Σ m Δu` [kg m/s] (per unit depth in 2D).
    pub fn apply(&self, position: &[Vector<D>], velocity: &mut [Vector<D>], mass: &[f64], dt: f64) -> Vector<D> {
        position
            .par_iter()
            .zip(velocity.par_iter_mut())
            .zip(mass.par_iter())
            .map(|((x, u), m)| {
                let s = self.strength(x);
                if s == 0.0 {
                    return Vector::<D>::zeros();
                }
                let new = self.velocity + (*u - self.velocity) * (-s * dt / self.relaxation_time).exp();
                let change = (new - *u) * *m;
                *u = new;
                change
            })
            .reduce_in_order(Vector::<D>::zeros, |a, b| a + b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Scene;

    #[test]
    fn the_zone_relaxes_to_the_stream_inside_only() {
        let zone = DampingZone::<2> {
            velocity: Vector::<2>::new(1.0, 0.0),
            axis: 0,
            from: 8.0,
            to: 10.0,
            relaxation_time: 0.5,
        };
        let position = [Vector::<2>::new(5.0, 1.0), Vector::<2>::new(9.0, 1.0), Vector::<2>::new(9.999, 1.0)];
        let mut velocity = [Vector::<2>::new(0.2, 0.3); 3];
        let dt = 0.1;
        let added = zone.apply(&position, &mut velocity, &[2.0; 3], dt);
        assert_eq!(velocity[0], Vector::<2>::new(0.2, 0.3), "outside the zone");
        // Half way, s = sin²(π/4) = 1/2.
        let decay = (-0.5 * dt / 0.5f64).exp();
        let expect = Vector::<2>::new(1.0 - 0.8 * decay, 0.3 * decay);
        assert!((velocity[1] - expect).norm() < 1e-14, "{:?}", velocity[1]);
        // Near the end, s → 1.
        let decay = (-dt / 0.5f64).exp();
        assert!((velocity[2] - Vector::<2>::new(1.0 - 0.8 * decay, 0.3 * decay)).norm() < 1e-6);
        let sum = (velocity[1] + velocity[2] - 2.0 * Vector::<2>::new(0.2, 0.3)) * 2.0;
        assert!((added - sum).norm() < 1e-14);
    }

    /// A channel periodic along x, free-slip walls above and below, fluid at rest, with a
    /// damping zone restoring `U = (1, 0)` m/s over its last fifth.
    const CHANNEL: &str = r#"
            dimension = 2
            [domain]
            min = [0.0, 0.0]
            max = [1.0, 1.0]
            periodic = [true, false]
            [resolution]
            dx = 0.05
            [fluid]
            density = 1000.0
            blocks = [{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }]
            [physics]
            viscosity = 0.01
            [walls]
            y_min = { condition = "free_slip" }
            y_max = { condition = "free_slip" }
            [damping_zone]
            velocity = [1.0, 0.0]
            from = 0.8
            to = 1.0
            relaxation_time = 0.1
        "#;

    #[test]
    fn a_zone_on_a_non_periodic_axis_is_rejected_by_key() {
        let text = CHANNEL;
        assert!(Scene::from_toml(text).is_ok());
        let e = Scene::from_toml(&text.replace("from = 0.8", "from = 0.8\naxis = 1")).unwrap_err().to_string();
        assert!(e.contains("`damping_zone.axis`"), "{e}");
        let e = Scene::from_toml(&text.replace("to = 1.0", "to = 0.7")).unwrap_err().to_string();
        assert!(e.contains("`damping_zone.to`"), "{e}");
        let e =
            Scene::from_toml(&text.replace("relaxation_time = 0.1", "relaxation_time = 0.0")).unwrap_err().to_string();
        assert!(e.contains("`damping_zone.relaxation_time`"), "{e}");
    }

    #[test]
    fn a_stream_that_starts_at_rest_is_guarded_at_the_zone_speed() {
        // The fluid starts at rest and only the zone sets it moving: the zone's speed is the
        // reference of the speed guard (10 × 1 m/s), so a particle at 20 m/s stops the run.
        let mut simulation = crate::simulation::Simulation::<2>::new(&Scene::from_toml(CHANNEL).unwrap()).unwrap();
        let particle = simulation.world.particles.range(crate::particles::Kind::Fluid).start + 45;
        simulation.world.particles.velocity[particle] = Vector::<2>::new(0.0, 20.0);
        let error = simulation.advance().unwrap_err();
        assert!(matches!(error, crate::world::SimulationError::SpeedBound { .. }), "{error}");
    }
}
