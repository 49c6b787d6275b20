//! How far a state is from incompressible, measured the same way for every scheme (the
//! Jacobi-lag study's comparison of the divergence each scheme leaves):
//!
//! - the renormalised velocity divergence `∇·u_i = Σ_j V_j (u_j − u_i) · (L_iᵀ ∇W_ij)`
//!   ([`crate::operators::Sph::divergence_renormalised`], exact for linear fields) [1/s];
//! - the difference divergence `Σ_j V_j (u_j − u_i) · ∇W_ij` ([`crate::operators::Sph::divergence`]), the form
//!   of the PPE's source (eq 13), which the semi-implicit scheme's projection zeroes at `r*`
//!   [1/s];
//! - the Shepard density error `ρ_i/ρ0 − 1` with `ρ_i = Σ_j m_j W_ij` the kernel sum of eq 6
//!   (self term included) over the fluid and the ghosts;
//!
//! each as the volume-weighted RMS over the fluid, `(Σ_i V_i e_i² / Σ_i V_i)^½`.
//!
//! The state is the one at the end of a step. Its ghosts are first refreshed from the fluid, as
//! the next step begins by doing (the refresh is a function of the fluid's state alone, so the
//! run goes on unchanged); the neighbour list is the one the step left, valid for these
//! positions (the time loop refreshes it at the end of every step).

use crate::operators::Matrix;
use crate::parallel::InOrder;
use crate::world::World;
use rayon::prelude::*;

/// One measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Incompressibility {
    /// RMS of the renormalised velocity divergence over the fluid [1/s].
    pub divergence_rms: f64,
    /// RMS of the difference divergence (the PPE source's form) over the fluid [1/s].
    pub difference_divergence_rms: f64,
    /// RMS of the Shepard density error `Σ_j m_j W_ij / ρ0 − 1` over the fluid.
    pub density_error_rms: f64,
    /// Fluid particles whose renormalisation moment is near singular (they get `L_i = I`).
    pub unrenormalised: usize,
}

/// The measurement's work arrays, kept between measurements.
#[derive(Debug, Clone, Default)]
pub struct IncompressibilityMeter<const D: usize> {
    correction: Vec<Matrix<D>>,
    divergence: Vec<f64>,
    difference_divergence: Vec<f64>,
    density: Vec<f64>,
}

impl<const D: usize> IncompressibilityMeter<D> {
    pub fn new() -> Self {
        Self::default()
    }

    /// Measures the state in `world` (its ghosts refreshed first, see the module).
    pub fn measure(&mut self, world: &mut World<D>) -> Incompressibility {
        world.update_ghosts();
        let rows = world.neighbours.len();
        self.correction.resize(rows, Matrix::<D>::zeros());
        self.divergence.resize(rows, 0.0);
        self.difference_divergence.resize(rows, 0.0);
        self.density.resize(rows, 0.0);
        let (particles, sph) = (&world.particles, world.sph());
        let unrenormalised = sph.renormalisation_matrix(&mut self.correction);
        sph.divergence_renormalised(&particles.velocity, &self.correction, &mut self.divergence);
        sph.divergence(&particles.velocity, &mut self.difference_divergence);
        sph.density_summation(&particles.mass, &mut self.density);
        let n = world.fluid_count();
        let volume = &particles.volume[..n];
        let rho0 = world.rho0;
        let (divergence, difference, density) = (&self.divergence, &self.difference_divergence, &self.density);
        let (total, div_sq, diff_sq, rho_sq) = volume
            .par_iter()
            .enumerate()
            .map(|(i, v)| {
                let error = density[i] / rho0 - 1.0;
                (*v, v * divergence[i] * divergence[i], v * difference[i] * difference[i], v * error * error)
            })
            .reduce_in_order(|| (0.0, 0.0, 0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3 + b.3));
        let rms = |sum: f64| if total > 0.0 { (sum / total).sqrt() } else { 0.0 };
        Incompressibility {
            divergence_rms: rms(div_sq),
            difference_divergence_rms: rms(diff_sq),
            density_error_rms: rms(rho_sq),
            unrenormalised,
        }
    }
}
