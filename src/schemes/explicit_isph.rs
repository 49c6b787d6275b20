//! The fully-explicit divergence-free ISPH of section 5 (Barcarolo, Le Touzé & de Vuyst).
//!
//! One step from `(r^n, u^n, p^n)`:
//! 1. prediction `u* = u^n + (ν ∇²u^n + F) Δt` (eq 10) with Morris' Laplacian (eq 7) at `r^n`,
//!    and `r* = r^n + u* Δt` (eq 11);
//! 2. `k` Jacobi sweeps of the PPE at `r*` (eq 19–22), starting from `p^n`:
//!    `p_i ← (B_i + Σ_j A_ij p_j) / Σ_j A_ij` with `A_ij = −2 V_j F_ij ≥ 0` (Morris' Laplacian,
//!    eq 9, written as `∇²p_i = Σ_j A_ij (p_j − p_i)`) and `B_i = −(ρ0/Δt) ∇·u*_i`; `k = 1` is
//!    the paper's scheme. Each sweep is one fused pass over the neighbour list computing
//!    `∇·u*_i`, `Σ_j A_ij` and `Σ_j A_ij p_j` together. With `scheme.density_relaxation` = γ
//!    (not in the paper) the source gains `γ (ρ0 − ρ*_i)/Δt²`, eq 16's density-invariance
//!    term, with the kernel sum `ρ*_i` in the same pass ([`DensityRelaxation`]);
//! 3. correction `u^{n+1} = u* − (Δt/ρ0) ∇p^{n+1}` (eq 12) with the symmetric gradient of eq 8
//!    at `r*`, `Σ_j V_j (p_i + p_j + 2 p_b) ∇W_ij` when a background pressure `p_b` is declared
//!    (or, as the scene chooses, the difference form or Sun et al.'s tensile control,
//!    [`crate::config::PressureGradientForm`]);
//! 4. if XSPH is declared, `Δu_i` of eq 23 from `u^{n+1}` at `r*`, added either to the
//!    velocity, `u^{n+1} ← u^{n+1} + Δu_i` (the paper's smoothing of the velocities, the
//!    default), or to the advection velocity only (Monaghan's form);
//! 5. `r^{n+1} = r^n + Δt ((u^{n+1} + u^n)/2)` (eq 14), plus `Δt Δu_i` for advection XSPH;
//! 6. if shifting is declared (not in the paper), Lind et al.'s (2012) shift
//!    `δr_i = −A h |u_i| Δt ∇C_i` with `∇C_i = Σ_j V_j ∇W_ij (1 + 0.2 (W_ij/W(Δx))⁴)`, summed at
//!    `r*` in the pressure-gradient pass (no extra pass over the neighbour list), each shift
//!    capped at 0.2 Δx (without the cap the cavity at Re = 1000, Δx = 0.005 lost a particle
//!    through the lid at t = 2.7 s; with it, it ran on past t = 4 s); at a detected free
//!    surface the shift is tangential ([`crate::stabilisation::Shifting::apply`]). With
//!    `stabilisation.shift_correction = "taylor_series"`, a shifted particle's velocity and
//!    pressure take their first-order Taylor values at its new place (as Lind et al. do,
//!    [`crate::stabilisation::Shifting::correct_by_taylor_series`]), one more pass over the neighbour list.
//!
//! Walls are impermeable: a predicted position `r*` or an end-of-step position past a wall is
//! put back at its mirror image with its normal velocity zeroed
//! ([`crate::boundary::ghosts::GhostWalls::put_back`]); a predicted position left past a wall would put
//! its ghost on the fluid side (the 2D dam break at Δx = 0.02 with Marrone's detector blew up
//! that way where the surge hits the far wall).
//!
//! The step is its plan ([`Steps::plan`] of [`ExplicitIsph`]): steps 1 and 3–6 are the stages of
//! [`crate::schemes::projection`], shared with the semi-implicit reference scheme
//! ([`crate::schemes::semi_implicit_isph`]), which differs only in step 2. [`Steps::measure_lag`] switches on the Jacobi-lag measurement
//! ([`crate::schemes::jacobi_lag`]): how far step 2's pressure is from the exact solution of its
//! PPE.
//!
//! Units: SI; `ρ0` kg/m³, `p` Pa, `V` m³ (m² in 2D).

use crate::domain::Vector;
use crate::free_surface::SurfaceCondition;
use crate::operators::{PressurePairs, Sph};
use crate::particles::Flags;
use crate::schemes::jacobi_lag::{JacobiLag, JacobiLagError, LagMeter};
use crate::schemes::projection::{self, pin_mean_pressure, Projected, Projection};
use crate::schemes::{Plan, Planned, Scheme, SchemeConfig, Shared, StepContext, Steps};
use crate::stabilisation::Shifting;
use crate::stabilisation::XsphTarget;
use crate::stages::Stage;
use crate::world::{SimulationError, World};
use nalgebra::{Vector3, Vector4};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The explicit scheme's `[scheme]` section (`kind = "explicit_isph"`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitIsphConfig {
    /// Jacobi sweeps of the PPE per step (eq 22; 1 is the paper's).
    #[serde(default = "one")]
    pub jacobi_sweeps: usize,
    /// The relaxation factor γ of a density-invariance term added to the divergence-free
    /// source, `(ρ0/Δt) ∇·u* + γ (ρ0 − ρ*)/Δt²` (eq 13 plus γ times eq 16's source, the
    /// relaxed ISPH_DFDI of Asai et al. 2012; not in the paper), in (0, 1]; absent for the
    /// paper's ISPH_DF. The DF source does not see an accumulated density error, so a
    /// column at rest can slowly compact; this term pushes it back. With a free surface only
    /// compression (`ρ* > ρ0`) drives it: the kernel sums near the surface are truncated.
    #[serde(default)]
    pub density_relaxation: Option<f64>,
}

fn one() -> usize {
    1
}

impl Default for ExplicitIsphConfig {
    fn default() -> Self {
        Self { jacobi_sweeps: 1, density_relaxation: None }
    }
}

impl SchemeConfig for ExplicitIsphConfig {
    fn build<const D: usize>(
        &self,
        world: &mut World<D>,
        shared: &Shared,
    ) -> Result<Box<dyn Scheme<D>>, SimulationError> {
        let Shared { xsph, pressure_pairs, shifting, mean_pressure, .. } = *shared;
        let state = ExplicitIsph::new(
            self.jacobi_sweeps,
            self.density_relaxation,
            xsph,
            pressure_pairs,
            shifting,
            mean_pressure,
        );
        Ok(Box::new(Planned::new(state, world)))
    }
}

/// The density-invariance term of the explicit PPE's source (`scheme.density_relaxation`):
/// `γ (ρ0 − ρ*_i)/Δt²`, with `ρ*_i = Σ_j m_j W_ij + m_i W(0)` the summation density at `r*`
/// (eq 16's source, relaxed by γ as in Asai et al. 2012) [kg/(m³ s²)].
#[derive(Debug, Clone, Copy)]
pub struct DensityRelaxation<'a> {
    /// The relaxation factor γ in (0, 1].
    pub factor: f64,
    /// Particle masses, fluid then ghosts [kg] (kg/m in 2D).
    pub mass: &'a [f64],
    /// Only a compression (`ρ* > ρ0`) drives the term: set with a free surface, where the
    /// kernel sums of the particles near the surface are truncated and would read as expansion.
    pub compression_only: bool,
}

impl DensityRelaxation<'_> {
    /// The term's share of the source at `kernel_sum` = `ρ*_i` [kg/(m³ s²)].
    fn source(&self, kernel_sum: f64, rho0: f64, dt: f64) -> f64 {
        let deviation = rho0 - kernel_sum;
        let deviation = if self.compression_only { deviation.min(0.0) } else { deviation };
        self.factor * deviation / (dt * dt)
    }
}

/// One Jacobi sweep of the PPE (eq 22) for the rows of `sph.neighbours`, fused in one pass:
/// `p_i ← (Σ_j A_ij p_j − S_i) / Σ_j A_ij` with `A_ij = −2 V_j F_ij`, the divergence-free source
/// `S_i = (ρ0/Δt) ∇·u_i` and `∇·u_i = Σ_j V_j F_ij (u_j − u_i) · r_ij`; with `density`, `S_i`
/// gains the density-invariance term [`DensityRelaxation`] (the kernel sum in the same pass).
/// A particle with no neighbour (no PPE row) gets zero pressure. Pairs beyond the kernel
/// support (the list's skin) are skipped. At a free surface, `surface` gives the dynamic
/// condition: `p_i = 0` on detected surface particles (no pass over their neighbours), or the
/// intrinsic denominator `max(Σ_j A_ij, A_full)`.
#[allow(clippy::too_many_arguments)]
pub fn jacobi_sweep<const D: usize>(
    sph: &Sph<'_, D>,
    velocity: &[Vector<D>],
    pressure: &[f64],
    rho0: f64,
    dt: f64,
    surface: SurfaceCondition<'_>,
    density: Option<DensityRelaxation<'_>>,
    out: &mut [f64],
) {
    let volume = sph.volume;
    let floor = match surface {
        SurfaceCondition::Intrinsic { full_diagonal } => full_diagonal,
        SurfaceCondition::Closed | SurfaceCondition::Dirichlet(_) => 0.0,
    };
    let self_weight = sph.kernel.value(0.0);
    out[..sph.neighbours.len()].par_iter_mut().enumerate().for_each(|(i, out)| {
        if let SurfaceCondition::Dirichlet(flags) = surface {
            if flags[i].contains(Flags::FREE_SURFACE) {
                *out = 0.0;
                return;
            }
        }
        let u_i = velocity[i];
        // (∇·u_i, Σ_j A_ij, Σ_j A_ij p_j) in one pass, and Σ_j m_j W_ij with the density term.
        let (divergence, sum_a, sum_ap, density_source) = match density {
            None => {
                let sums = sph.sum(i, Vector3::zeros(), |j, r_ij, _, f| {
                    let vf = volume[j] * f;
                    Vector3::new(vf * (velocity[j] - u_i).dot(&r_ij), -2.0 * vf, -2.0 * vf * pressure[j])
                });
                (sums[0], sums[1], sums[2], 0.0)
            }
            Some(relaxation) => {
                let mass = relaxation.mass;
                let sums = sph.sum(i, Vector4::zeros(), |j, r_ij, w, f| {
                    let vf = volume[j] * f;
                    Vector4::new(vf * (velocity[j] - u_i).dot(&r_ij), -2.0 * vf, -2.0 * vf * pressure[j], mass[j] * w)
                });
                let kernel_sum = sums[3] + mass[i] * self_weight;
                (sums[0], sums[1], sums[2], relaxation.source(kernel_sum, rho0, dt))
            }
        };
        let source = rho0 / dt * divergence + density_source;
        *out = if sum_a > 0.0 { (sum_ap - source) / sum_a.max(floor) } else { 0.0 };
    });
}

/// The explicit ISPH scheme: [`Projection`] around `k` Jacobi sweeps of the PPE.
#[derive(Debug, Clone)]
pub struct ExplicitIsph<const D: usize> {
    jacobi_sweeps: usize,
    /// γ of the density-invariance term of the source (`scheme.density_relaxation`), if any.
    density_relaxation: Option<f64>,
    /// In a closed or periodic domain the PPE fixes the pressure only up to a constant, and
    /// the Jacobi sweeps let its mean drift; the volume-weighted mean is then held here [Pa].
    mean_pressure: Option<f64>,
    pressure_new: Vec<f64>,
    projection: Projection<D>,
    /// The Jacobi-lag measurement, when switched on (boxed: it holds a whole PPE system).
    lag: Option<Box<LagMeter<D>>>,
}

impl<const D: usize> Steps<D> for ExplicitIsph<D> {
    const NAME: &'static str = "explicit_isph";

    /// The paper's step (section 5), each stage only where the scene calls for it: the
    /// shared prediction (ghosts at `r^n`, viscous term, body force, `u*` and `r*`, the list
    /// and the ghosts at `r*`, the free surface), the Jacobi sweeps (and the lag, when it is
    /// measured), the shared correction (eq 12, XSPH, eq 14, shifting).
    fn plan(&self, world: &World<D>) -> Plan<Self, D> {
        projection::plan(world, &self.projection, |plan| {
            plan.then(Stage::PressurePoisson, Self::jacobi_sweeps).then_if(
                self.lag.is_some(),
                Stage::Measurement,
                Self::measure_lag_of_step,
            )
        })
    }

    fn prepare(&mut self, world: &World<D>) {
        self.projection.size_arrays(world);
        self.pressure_new.resize(world.fluid_count(), 0.0);
    }

    fn last_lag(&self) -> Option<&JacobiLag> {
        self.lag.as_ref().and_then(|meter| meter.last())
    }

    /// Switches the Jacobi-lag measurement on, every `every` steps, or off (`None`, the default:
    /// then it costs nothing). A measured step also assembles the PPE its sweeps approximate
    /// and solves it by sparse Cholesky (timed as [`Stage::Measurement`]); the step itself is
    /// unchanged. Needs a closed or periodic domain (a pinned mean pressure). The plan changes
    /// with it: [`crate::simulation::Simulation::measure_lag`] switches it and replans.
    fn measure_lag(&mut self, every: Option<u64>) -> Result<(), JacobiLagError> {
        if every.is_some() && self.density_relaxation.is_some() {
            return Err(JacobiLagError::DensityRelaxation);
        }
        self.lag = match (every, self.mean_pressure) {
            (None, _) => None,
            (Some(_), None) => return Err(JacobiLagError::OpenDomain),
            (Some(every), Some(mean)) => Some(Box::new(LagMeter::new(every, self.jacobi_sweeps, mean)?)),
        };
        Ok(())
    }
}

impl<const D: usize> Projected<D> for ExplicitIsph<D> {
    fn projection_mut(&mut self) -> &mut Projection<D> {
        &mut self.projection
    }
}

impl<const D: usize> ExplicitIsph<D> {
    /// The scheme with `jacobi_sweeps` sweeps per step and, with `density_relaxation` = γ, the
    /// density-invariance term in the source ([`DensityRelaxation`]); `mean_pressure` pins the
    /// mean pressure of a closed or periodic domain (no Dirichlet boundary).
    pub fn new(
        jacobi_sweeps: usize,
        density_relaxation: Option<f64>,
        xsph: Option<(f64, XsphTarget)>,
        pressure_pairs: PressurePairs,
        shifting: Option<Shifting>,
        mean_pressure: Option<f64>,
    ) -> Self {
        Self {
            jacobi_sweeps,
            density_relaxation,
            mean_pressure,
            pressure_new: Vec::new(),
            projection: Projection::new(xsph, pressure_pairs, shifting),
            lag: None,
        }
    }

    /// The shared prediction and correction, with `r*` and `u*` of the last step.
    pub fn projection(&self) -> &Projection<D> {
        &self.projection
    }

    /// Step 2: `k` fused Jacobi sweeps at `r*` (eq 22) from `p^n`, the mean pinned in a closed
    /// domain and the ghosts mirrored after each. `k` passes.
    fn jacobi_sweeps(&mut self, world: &mut World<D>, context: &StepContext) -> Result<u32, SimulationError> {
        let n_fluid = world.fluid_count();
        if let Some(meter) = self.lag.as_mut().filter(|meter| meter.due(context.step)) {
            meter.record_start(&world.particles.pressure[..n_fluid]);
        }
        let (rho0, dt) = (world.rho0, context.dt);
        for _ in 0..self.jacobi_sweeps {
            let sph = self.projection.at_star(world);
            let velocity_star = self.projection.velocity_star();
            let surface = match &world.free_surface {
                Some(treatment) => treatment.condition(&world.particles.flags),
                None => SurfaceCondition::Closed,
            };
            let density = self.density_relaxation.map(|factor| DensityRelaxation {
                factor,
                mass: &world.particles.mass,
                compression_only: world.free_surface.is_some(),
            });
            let pressure = &world.particles.pressure;
            jacobi_sweep(&sph, velocity_star, pressure, rho0, dt, surface, density, &mut self.pressure_new);
            if let Some(target) = self.mean_pressure {
                pin_mean_pressure(&mut self.pressure_new, &world.particles.volume[..n_fluid], target);
            }
            world.particles.pressure[..n_fluid].copy_from_slice(&self.pressure_new);
            if let Some(ghosts) = &world.ghosts {
                ghosts.update_pressures(&mut world.particles.pressure, self.projection.position_star(), n_fluid);
            }
        }
        Ok(self.jacobi_sweeps as u32)
    }

    /// The Jacobi lag of this step's sweeps, on the steps the measurement is due.
    fn measure_lag_of_step(&mut self, world: &mut World<D>, context: &StepContext) -> Result<u32, SimulationError> {
        if let Some(meter) = self.lag.as_mut() {
            meter.measure_step(world, &self.projection, context)?;
        }
        Ok(0)
    }
}
