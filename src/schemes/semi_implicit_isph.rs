//! The semi-implicit ISPH of section 4: the reference the explicit scheme is measured against.
//!
//! The step is the explicit scheme's ([`crate::schemes::explicit_isph`], through the shared
//! stages of [`crate::schemes::projection`]): prediction (eq 10–11) with the viscous term and body force, ghosts at `r*`,
//! the correction with the symmetric gradient (eq 8, 12) and its background-pressure, XSPH and
//! shifting options, and the position update (eq 14). Only step 2 differs: the PPE is solved
//! to a tolerance, or exactly, every step instead of by Jacobi sweeps.
//!
//! # The two PPEs
//! Morris' Laplacian (eq 9) at `r*` is `∇²p_i = Σ_j A_ij (p_j − p_i)`, `A_ij = −2 V_j F_ij ≥ 0`
//! [1/m²], the same operator as [`crate::schemes::explicit_isph::jacobi_sweep`]. Rows are the
//! fluid particles `i`, unknowns their pressures `p^{n+1}` [Pa]:
//!
//! - ISPH_DF (eq 13). Taking the divergence of eq 12, `u^{n+1} = u* − (Δt/ρ0) ∇p`, and asking
//!   `∇·u^{n+1} = 0` gives `∇²p_i = (ρ0/Δt) ∇·u*_i` with the difference divergence
//!   `∇·u*_i = Σ_j V_j (u*_j − u*_i)·∇W_ij` [1/s]; units Pa/m² = kg/(m³ s²) on both sides. (Eq
//!   13 as printed carries a minus sign on the right that contradicts eq 12; the explicit
//!   scheme, and this one, use the sign that makes `u^{n+1}` divergence-free.)
//! - ISPH_DI (eq 16). `∇·((1/ρ0) ∇p_i) = (ρ0 − ρ*_i)/(ρ0 Δt²)`; multiplying by `ρ0`,
//!   `∇²p_i = (ρ0 − ρ*_i)/Δt²` [kg/(m³ s²) = Pa/m²], with `ρ*_i = m_i W(0) + Σ_j m_j W_ij` the
//!   density summation (eq 6, self term included) at `r*` over fluid and ghost particles. A
//!   compressed particle (`ρ* > ρ0`) gets a negative Laplacian, a pressure maximum, which
//!   pushes its neighbours away. To first order `ρ* − ρ^n = −ρ0 Δt ∇·u*`, so with `ρ^n = ρ0`
//!   the two sources agree.
//!
//! The linear system, its assembly and its solvers are [`crate::ppe`]'s. [`Steps::measure_lag`]
//! switches on the Jacobi-lag measurement ([`crate::schemes::jacobi_lag`]) here too: the
//! solved pressure against the exact solution of the same PPE, the measure's floor.

use crate::operators::PressurePairs;
use crate::ppe::{
    solver_name, Consistency, PpeBoundary, PpeSolver, PpeSource, PpeVariant, PressureSolveError, PressureSystem,
    SolveInfo,
};
use crate::schemes::jacobi_lag::{JacobiLag, JacobiLagError, LagMeter};
use crate::schemes::projection::{self, pin_mean_pressure, Projected, Projection};
use crate::schemes::{Plan, Planned, Scheme, SchemeConfig, Shared, StepContext, Steps};
use crate::stabilisation::Shifting;
use crate::stabilisation::XsphTarget;
use crate::stages::Stage;
use crate::world::{SimulationError, World};
use serde::{Deserialize, Serialize};

/// The semi-implicit scheme's `[scheme]` section (`kind = "semi_implicit_isph"`): the
/// explicit scheme's step with the PPE solved to a tolerance (or exactly) every step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SemiImplicitIsphConfig {
    /// Which PPE (default: divergence-free, eq 13).
    #[serde(default)]
    pub variant: PpeVariant,
    /// How the PPE is solved (default: Jacobi-preconditioned conjugate gradient).
    #[serde(default)]
    pub solver: PpeSolver,
}

impl SchemeConfig for SemiImplicitIsphConfig {
    fn build<const D: usize>(
        &self,
        world: &mut World<D>,
        shared: &Shared,
    ) -> Result<Box<dyn Scheme<D>>, SimulationError> {
        let Shared { xsph, pressure_pairs, shifting, mean_pressure, .. } = *shared;
        let state = SemiImplicitIsph::new(self.variant, self.solver, xsph, pressure_pairs, shifting, mean_pressure);
        Ok(Box::new(Planned::new(state, world)))
    }
}

/// State and work arrays of the semi-implicit scheme (no allocation once warmed up, until the
/// neighbour list is rebuilt).
#[derive(Debug, Clone)]
pub struct SemiImplicitIsph<const D: usize> {
    variant: PpeVariant,
    solver: PpeSolver,
    /// The volume-weighted mean fluid pressure held fixed in a closed or periodic domain
    /// [Pa]; `None` with a free surface, whose dynamic condition fixes the level.
    mean_pressure: Option<f64>,
    projection: Projection<D>,
    /// Boxed: it holds the whole assembled system.
    system: Box<PressureSystem>,
    last: Option<SolveInfo>,
    /// The Jacobi-lag measurement, when switched on (boxed: it holds a whole PPE system).
    lag: Option<Box<LagMeter<D>>>,
}

impl<const D: usize> Steps<D> for SemiImplicitIsph<D> {
    const NAME: &'static str = "semi_implicit_isph";

    /// The explicit scheme's plan with the PPE solved in place of the Jacobi sweeps (and the
    /// lag, when it is measured).
    fn plan(&self, world: &World<D>) -> Plan<Self, D> {
        projection::plan(world, &self.projection, |plan| {
            plan.then(Stage::PressurePoisson, Self::solve).then_if(
                self.lag.is_some(),
                Stage::Measurement,
                Self::measure_lag_of_step,
            )
        })
    }

    fn prepare(&mut self, world: &World<D>) {
        self.projection.size_arrays(world);
    }

    fn last_solve(&self) -> Option<&SolveInfo> {
        self.last.as_ref()
    }

    fn last_lag(&self) -> Option<&JacobiLag> {
        self.lag.as_ref().and_then(|meter| meter.last())
    }

    /// Switches the lag measurement on every `every` steps, or off. Needs a closed or periodic
    /// domain (a pinned mean pressure) and the divergence-free PPE, which the measure solves.
    fn measure_lag(&mut self, every: Option<u64>) -> Result<(), JacobiLagError> {
        if every.is_some() && self.variant != PpeVariant::DivergenceFree {
            return Err(JacobiLagError::DensityInvariant);
        }
        self.lag = match (every, self.mean_pressure) {
            (None, _) => None,
            (Some(_), None) => return Err(JacobiLagError::OpenDomain),
            (Some(every), Some(mean)) => Some(Box::new(LagMeter::of_solved(every, mean)?)),
        };
        Ok(())
    }
}

impl<const D: usize> Projected<D> for SemiImplicitIsph<D> {
    fn projection_mut(&mut self) -> &mut Projection<D> {
        &mut self.projection
    }
}

impl<const D: usize> SemiImplicitIsph<D> {
    /// The scheme; in a closed or periodic domain the volume-weighted mean pressure is held at
    /// `mean_pressure` [Pa] (`None` for a free-surface flow).
    pub fn new(
        variant: PpeVariant,
        solver: PpeSolver,
        xsph: Option<(f64, XsphTarget)>,
        pressure_pairs: PressurePairs,
        shifting: Option<Shifting>,
        mean_pressure: Option<f64>,
    ) -> Self {
        Self {
            variant,
            solver,
            mean_pressure,
            projection: Projection::new(xsph, pressure_pairs, shifting),
            system: Box::default(),
            last: None,
            lag: None,
        }
    }

    /// The shared prediction and correction, with `r*` and `u*` of the last step.
    pub fn projection(&self) -> &Projection<D> {
        &self.projection
    }

    pub fn variant(&self) -> PpeVariant {
        self.variant
    }

    pub fn solver(&self) -> PpeSolver {
        self.solver
    }

    /// The PPE assembled and solved at `r*` as a stage. One pass.
    fn solve(&mut self, world: &mut World<D>, context: &StepContext) -> Result<u32, SimulationError> {
        if let Some(meter) = self.lag.as_mut().filter(|meter| meter.due(context.step)) {
            meter.record_start(&world.particles.pressure[..world.fluid_count()]);
        }
        self.solve_pressure(world, context.dt).map_err(|e| e.at(context.step, context.time))?;
        Ok(1)
    }

    /// The lag of this step's solved pressure, on the steps the measurement is due.
    fn measure_lag_of_step(&mut self, world: &mut World<D>, context: &StepContext) -> Result<u32, SimulationError> {
        if let Some(meter) = self.lag.as_mut() {
            meter.measure_step(world, &self.projection, context)?;
        }
        Ok(0)
    }

    /// Assembles and solves the PPE at `r*`, pins the mean and sets the fluid and ghost
    /// pressures.
    fn solve_pressure(&mut self, world: &mut World<D>, dt: f64) -> Result<(), PressureSolveError> {
        let n = world.fluid_count();
        let symmetric = !matches!(self.solver, PpeSolver::BiCgStab { .. });
        let sph = self.projection.at_star(world);
        let velocity = self.projection.velocity_star();
        let source = PpeSource::of_variant(self.variant, velocity, &world.particles.mass, world.rho0, dt);
        let surface = world.free_surface.as_ref().map(|_| &world.particles.flags[..n]);
        self.system.assemble(&sph, source, PpeBoundary::of_ghosts(world.ghosts.as_ref(), surface), symmetric)?;
        let consistency_change = self.system.make_consistent(Consistency::Diagonal);
        let (iterations, relative_residual) = self.system.solve(&self.solver, &world.particles.pressure[..n])?;

        let particles = &mut world.particles;
        particles.pressure[..n].copy_from_slice(self.system.solution());
        if let Some(mean) = self.mean_pressure {
            pin_mean_pressure(&mut particles.pressure[..n], &particles.volume[..n], mean);
        }
        if let Some(ghosts) = &world.ghosts {
            ghosts.update_pressures(&mut world.particles.pressure, self.projection.position_star(), n);
        }
        self.last = Some(SolveInfo {
            solver: solver_name(&self.solver),
            unknowns: n,
            nonzeros: self.system.nonzeros(),
            iterations,
            relative_residual,
            consistency_change,
            grounded_groups: self.system.grounded_groups(),
        });
        world.ppe_grounded_groups += self.system.grounded_groups() as u64;
        Ok(())
    }
}
