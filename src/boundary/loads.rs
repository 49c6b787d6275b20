//! The force the fluid exerts on each body, from the rate of momentum its ghosts give the
//! fluid.

use super::GhostWalls;
use crate::domain::Vector;
use crate::operators::Sph;
use crate::parallel::InOrder;
use rayon::prelude::*;

/// The force the fluid exerts on one body [N, per unit depth in 2D], split as the paper's
/// momentum equation is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Load<const D: usize> {
    /// From the pressure gradient (eq 8).
    pub pressure: Vector<D>,
    /// From the viscous term (eq 7).
    pub viscous: Vector<D>,
}

impl<const D: usize> Load<D> {
    pub fn total(&self) -> Vector<D> {
        self.pressure + self.viscous
    }
}

/// What [`loads`] needs of the fluid and its ghosts.
pub struct LoadInput<'a, const D: usize> {
    /// The operators at the positions the pressures and velocities belong to.
    pub sph: Sph<'a, D>,
    /// Mass of every particle [kg].
    pub mass: &'a [f64],
    pub pressure: &'a [f64],
    /// Fluid velocities (the first `n_fluid` entries are read) [m/s].
    pub velocity: &'a [Vector<D>],
    /// The ghosts, refreshed at the same positions (their viscous velocities and which body
    /// each is an image across).
    pub ghosts: &'a GhostWalls<D>,
    pub n_fluid: usize,
    pub rho0: f64,
    /// Kinematic viscosity ν [m²/s], if any.
    pub viscosity: Option<f64>,
    /// The background pressure `p_b` of eq 12, if declared [Pa].
    pub background_pressure: f64,
}

/// The force on each of `bodies` bodies: minus the rate of momentum the body's ghosts give the
/// fluid, pair by pair, with the scheme's own operators:
///
/// `F_p = Σ_i Σ_g (m_i/ρ0) V_g (p_i + p_g + 2 p_b) ∇W_ig` (eq 8),
/// `F_v = −Σ_i Σ_g m_i 2 ν V_g (u_i − u_g) F_ig` (eq 7, `u_g` the viscous ghost velocity),
///
/// summed over fluid particles `i` and the ghosts `g` of the body within the support. The
/// symmetric pair sum is a quadrature of `−∮ p n dS` (`tests/integration/bodies.rs`)
/// whichever pair form moves the fluid: with the difference form or the tensile control
/// ([`crate::config::PressureGradientForm`]) the fluid's pair forces are not antisymmetric, so
/// the rate of momentum the ghosts give it is not the body's load. A
/// fluid particle within the support of a mirror ghost of a body is within the ghost layer of
/// the body, so it is a body ghost's source: only those are visited (with a box, the fluid
/// within the kernel support of a body).
pub fn loads<const D: usize>(input: &LoadInput<'_, D>) -> Vec<Load<D>> {
    let LoadInput { sph, mass, pressure, velocity, ghosts, n_fluid, rho0, .. } = *input;
    let zero = || vec![Load { pressure: Vector::<D>::zeros(), viscous: Vector::<D>::zeros() }; ghosts.bodies().len()];
    let viscous_ghost_velocity = ghosts.viscous_velocity();
    // A box's fixed ghosts have no source: a fluid particle with one in its support lies
    // within the support of the box.
    let support = sph.kernel.support();
    let mut near: Vec<usize> = if ghosts.has_fixed() {
        (0..n_fluid)
            .into_par_iter()
            .filter(|&i| ghosts.bodies().iter().any(|b| b.shape.signed_distance(&sph.position[i]) < support))
            .collect()
    } else {
        let sources = ghosts.sources();
        (0..sources.len()).filter(|&g| ghosts.body_of(g).is_some()).map(|g| sources[g] as usize).collect()
    };
    near.sort_unstable();
    near.dedup();
    let nu = input.viscosity.unwrap_or(0.0);
    let background = 2.0 * input.background_pressure;
    near.into_par_iter().fold_in_order(
        zero,
        |mut acc, i| {
            let (p_i, u_i) = (pressure[i] + background, velocity[i]);
            sph.for_each_neighbour(i, |j, r_ij, _, f| {
                let Some(g) = j.checked_sub(n_fluid) else { return };
                let Some(b) = ghosts.body_of(g) else { return };
                let v_j = sph.volume[j];
                let load = &mut acc[b];
                load.pressure += r_ij * (mass[i] / rho0 * v_j * (p_i + pressure[j]) * f);
                load.viscous -= (u_i - viscous_ghost_velocity[g]) * (mass[i] * 2.0 * nu * v_j * f);
            });
            acc
        },
        |mut a, b| {
            for (x, y) in a.iter_mut().zip(b) {
                x.pressure += y.pressure;
                x.viscous += y.viscous;
            }
            a
        },
    )
}
