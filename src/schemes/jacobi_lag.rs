//! The Jacobi lag of the explicit scheme: how far its pressure `p^{n+1}` — `k` Jacobi sweeps
//! (eq 21–22) of the PPE at `r*` started from `p^n` — is from the exact solution of that PPE.
//! Measured on the semi-implicit scheme, whose pressure is a solution of the same PPE, the lag
//! is the measure's own floor: round-off with the direct solver, the solver's tolerance with an
//! iterative one.
//!
//! At a measured step the PPE the sweeps approximate is assembled from the same positions `r*`,
//! the same `A_ij` (Morris' Laplacian, eq 9) and the same `B_i = (ρ0/Δt) ∇·u*_i` (eq 13), ghosts
//! folded into their sources as in [`crate::schemes::semi_implicit_isph`], and solved by the
//! direct (sparse Cholesky) solver. Its right-hand side is made consistent with the sweep's
//! weights ([`Consistency::Sweep`]), so that the exact solution pinned to the scheme's mean
//! pressure is the fixed point the pinned sweeps converge to: both pressures are compared at
//! the same level. The measurement reads the step's state and changes nothing in it.
//!
//! The exact solution removes all the divergence `u*` carries, the divergence the flow has
//! accumulated over earlier steps as well as this step's prediction's. So the lag is also
//! measured against the exact solution of the incremental problem, the same PPE with the
//! source of this step's prediction only, `B_i = (ρ0/Δt) ∇·(u* − u^n)_i` (`u* − u^n` mirrored
//! onto the ghosts as `u*` is): what the sweeps would have to reach if the flow carried no
//! divergence into the step.

use crate::domain::Vector;
use crate::parallel::InOrder;
use crate::ppe::PpeSolver;
use crate::ppe::{Consistency, PpeBoundary, PpeSource, PressureSolveError, PressureSystem};
use crate::schemes::projection::{pin_mean_pressure, Projection};
use crate::schemes::StepContext;
use crate::world::{SimulationError, World};
use rayon::prelude::*;
use thiserror::Error;

/// The Jacobi lag at one step. Norms are volume-weighted over the fluid; differences are taken
/// relative to the exact pressure's deviation from its (pinned) mean, which the pressure level
/// does not change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JacobiLag {
    /// The step measured (`p^{n+1}` is its pressure).
    pub step: u64,
    /// Time at the end of the step, `t^{n+1}` [s].
    pub time: f64,
    /// The step's Δt [s].
    pub dt: f64,
    /// Jacobi sweeps per step; 0 for the semi-implicit scheme, which solves the PPE.
    pub sweeps: usize,
    /// `‖p^{n+1} − p_exact‖₂ / ‖p_exact − p̄‖₂`.
    pub relative_l2: f64,
    /// `‖p^{n+1} − p_exact‖∞ / ‖p_exact − p̄‖∞`.
    pub relative_linf: f64,
    /// `‖p^{n+1} − p̄‖₂ / ‖p_exact − p̄‖₂`: the size of the explicit pressure's variation
    /// against the exact one's (1 when the shapes agree).
    pub relative_size: f64,
    /// `‖p^n − p_exact‖₂ / ‖p_exact − p̄‖₂`: the same difference for the sweeps' starting
    /// guess, so `relative_l2 / relative_l2_start` is what the `k` sweeps achieved.
    pub relative_l2_start: f64,
    /// `‖g − N p^{n+1}‖/‖g‖`, the row-form residual of the explicit pressure.
    pub residual_explicit: f64,
    /// `‖g − N p_exact‖/‖g‖` of the direct solution (rounding only).
    pub residual_exact: f64,
    /// The consistency correction of the right-hand side, `‖λ w‖/‖g‖`.
    pub consistency_change: f64,
    /// `‖p^{n+1} − p_incremental‖₂ / ‖p_incremental − p̄‖₂`: the lag behind the exact solution of
    /// the incremental problem (this step's prediction only, see the module).
    pub relative_l2_incremental: f64,
    /// `‖p_incremental − p̄‖₂ / ‖p_exact − p̄‖₂`: the incremental solution's share of the exact
    /// one's variation (small when the source is mostly accumulated divergence).
    pub incremental_size: f64,
    /// Unknowns of the PPE (fluid particles).
    pub unknowns: usize,
}

/// Why the Jacobi lag cannot be measured.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum JacobiLagError {
    #[error("the Jacobi-lag interval must be at least one step")]
    ZeroInterval,
    #[error(
        "the Jacobi lag needs a closed or periodic domain: without a pinned mean pressure the level of the \
         explicit pressure drifts and the PPE has no unique solution to compare it with"
    )]
    OpenDomain,
    #[error(
        "the Jacobi lag compares the sweeps with the divergence-free PPE, and scheme.density_relaxation \
         changes the source: measure it without the density term"
    )]
    DensityRelaxation,
    #[error(
        "the Jacobi lag compares with the divergence-free PPE, and scheme.variant = \"density_invariant\" \
         solves another: measure it with the divergence-free variant"
    )]
    DensityInvariant,
    #[error("the Jacobi lag measures an ISPH scheme's pressure against its PPE; this scene runs {scheme}")]
    NotIsph { scheme: &'static str },
}

/// The measurement's state: its interval, the scheme's sweeps and mean pressure, the assembled
/// system and work arrays, the last lag.
#[derive(Debug, Clone)]
pub struct LagMeter<const D: usize> {
    every: u64,
    sweeps: usize,
    /// How the measured scheme's PPE is made consistent: the exact solution compared is that of
    /// the PPE the scheme approximates.
    consistency: Consistency,
    /// The scheme's pinned mean pressure [Pa].
    mean_pressure: f64,
    system: PressureSystem,
    /// `p^n` of the fluid, the sweeps' starting guess [Pa].
    start: Vec<f64>,
    /// The exact solution pinned to the scheme's mean [Pa].
    exact: Vec<f64>,
    /// The incremental problem's source velocity `u* − u^n`, fluid then ghosts [m/s].
    increment: Vec<Vector<D>>,
    /// The incremental problem's exact solution pinned to the scheme's mean [Pa].
    incremental: Vec<f64>,
    last: Option<JacobiLag>,
}

impl<const D: usize> LagMeter<D> {
    /// A measurement every `every` steps (steps `every`, `2 every`, …) of the explicit scheme
    /// with `sweeps` sweeps per step whose mean pressure is pinned at `mean_pressure` [Pa].
    pub fn new(every: u64, sweeps: usize, mean_pressure: f64) -> Result<Self, JacobiLagError> {
        Self::measuring(every, sweeps, Consistency::Sweep, mean_pressure)
    }

    /// A measurement every `every` steps of the semi-implicit scheme (its PPE made consistent
    /// by [`Consistency::Diagonal`], as it solves it), mean pressure pinned at `mean_pressure`.
    pub fn of_solved(every: u64, mean_pressure: f64) -> Result<Self, JacobiLagError> {
        Self::measuring(every, 0, Consistency::Diagonal, mean_pressure)
    }

    fn measuring(
        every: u64,
        sweeps: usize,
        consistency: Consistency,
        mean_pressure: f64,
    ) -> Result<Self, JacobiLagError> {
        if every == 0 {
            return Err(JacobiLagError::ZeroInterval);
        }
        Ok(Self {
            every,
            sweeps,
            consistency,
            mean_pressure,
            system: PressureSystem::new(),
            start: Vec::new(),
            exact: Vec::new(),
            increment: Vec::new(),
            incremental: Vec::new(),
            last: None,
        })
    }

    /// Whether step `step` is measured.
    pub fn due(&self, step: u64) -> bool {
        step % self.every == 0
    }

    /// Keeps `p^n` of the fluid before the PPE stage of a measured step.
    pub fn record_start(&mut self, pressure: &[f64]) {
        self.start.clear();
        self.start.extend_from_slice(pressure);
    }

    /// Measures the lag of the fluid pressures now in `world` (after the PPE stage of step `step`,
    /// which ends at `time` [s]) against the exact solution of the PPE at the projection's `r*`.
    pub fn measure(
        &mut self,
        world: &World<D>,
        projection: &Projection<D>,
        dt: f64,
        step: u64,
        time: f64,
    ) -> Result<(), PressureSolveError> {
        let mean_pressure = self.mean_pressure;
        let n = world.fluid_count();
        let sph = projection.at_star(world);
        let source = PpeSource::DivergenceFree { velocity: projection.velocity_star(), rho0: world.rho0, dt };
        self.system.assemble(&sph, source, PpeBoundary::of_ghosts(world.ghosts.as_ref(), None), true)?;
        let consistency_change = self.system.make_consistent(self.consistency);
        let explicit = &world.particles.pressure[..n];
        self.system.solve(&PpeSolver::Direct, explicit)?;
        self.exact.clear();
        self.exact.extend_from_slice(self.system.solution());
        let volume = &world.particles.volume[..n];
        pin_mean_pressure(&mut self.exact, volume, mean_pressure);
        let residual_explicit = self.system.relative_residual(explicit)?;
        let residual_exact = self.system.relative_residual(&self.exact)?;

        // The incremental problem: the same system with the source of `u* − u^n` alone.
        let (velocity_star, velocity_old) = (projection.velocity_star(), projection.velocity_old());
        self.increment.clear();
        self.increment.extend((0..n).map(|i| velocity_star[i] - velocity_old[i]));
        self.increment.resize(velocity_star.len(), Vector::<D>::zeros());
        if let Some(ghosts) = &world.ghosts {
            let offset = world.body_force.map(|force| force * dt).unwrap_or_else(Vector::<D>::zeros);
            ghosts.mirror_velocities(&mut self.increment, n, &offset);
        }
        let source = PpeSource::DivergenceFree { velocity: &self.increment, rho0: world.rho0, dt };
        self.system.assemble(&sph, source, PpeBoundary::of_ghosts(world.ghosts.as_ref(), None), true)?;
        self.system.make_consistent(self.consistency);
        self.system.solve(&PpeSolver::Direct, explicit)?;
        self.incremental.clear();
        self.incremental.extend_from_slice(self.system.solution());
        pin_mean_pressure(&mut self.incremental, volume, mean_pressure);

        let (exact, incremental) = (&self.exact, &self.incremental);
        let (size_l2, size_linf) = weighted_norms(volume, |i| exact[i] - mean_pressure);
        let (incremental_l2, _) = weighted_norms(volume, |i| incremental[i] - mean_pressure);
        let (lag_incremental_l2, _) = weighted_norms(volume, |i| explicit[i] - incremental[i]);
        let (lag_l2, lag_linf) = weighted_norms(volume, |i| explicit[i] - exact[i]);
        let (explicit_l2, _) = weighted_norms(volume, |i| explicit[i] - mean_pressure);
        let (start_l2, _) = weighted_norms(volume, |i| self.start.get(i).map_or(f64::NAN, |p| p - exact[i]));
        self.last = Some(JacobiLag {
            step,
            time,
            dt,
            sweeps: self.sweeps,
            relative_l2: relative(lag_l2, size_l2),
            relative_linf: relative(lag_linf, size_linf),
            relative_size: relative(explicit_l2, size_l2),
            relative_l2_start: relative(start_l2, size_l2),
            residual_explicit,
            residual_exact,
            consistency_change,
            relative_l2_incremental: relative(lag_incremental_l2, incremental_l2),
            incremental_size: relative(incremental_l2, size_l2),
            unknowns: n,
        });
        Ok(())
    }

    /// The measurement stage of a scheme: on the steps it is due, [`LagMeter::measure`] of the
    /// step `context` describes (the pressure is that of `t^{n+1}`).
    pub fn measure_step(
        &mut self,
        world: &World<D>,
        projection: &Projection<D>,
        context: &StepContext,
    ) -> Result<(), SimulationError> {
        let StepContext { step, time, dt } = *context;
        if self.due(step) {
            self.measure(world, projection, dt, step, time + dt).map_err(|e| e.at(step, time))?;
        }
        Ok(())
    }

    /// The last measurement (`None` before the first measured step).
    pub fn last(&self) -> Option<&JacobiLag> {
        self.last.as_ref()
    }
}

/// The volume-weighted L2 norm `(Σ_i V_i e_i²)^½` and the L∞ norm of `e_i = error(i)`.
fn weighted_norms(volume: &[f64], error: impl Fn(usize) -> f64 + Sync) -> (f64, f64) {
    let (squares, largest) = volume
        .par_iter()
        .enumerate()
        .map(|(i, v)| {
            let e = error(i);
            (v * e * e, e.abs())
        })
        .reduce_in_order(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1.max(b.1)));
    (squares.sqrt(), largest)
}

/// `difference / size`, 0 when both vanish.
fn relative(difference: f64, size: f64) -> f64 {
    if difference == 0.0 {
        0.0
    } else {
        difference / size
    }
}
