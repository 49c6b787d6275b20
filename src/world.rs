//! The world every scheme steps: particles, walls and their ghosts, neighbour list, kernel
//! and the fluid's physical constants, with what a step asks of them (list rebuilds, ghost
//! refreshes, the health check) and the errors that stop a run.
//!
//! The neighbour list is built with a skin (a search radius larger than the kernel support) and
//! reused while every particle has moved less than half the skin since it was built; it is
//! rebuilt — particles sorted by cell first, for memory locality — at the end of a step that
//! used the skin up, and, without sorting, in the middle of a step whose predicted positions
//! went beyond it. Pair loops skip pairs beyond the support, so results do not depend on the
//! skin.

use crate::boundary::loads::{self, Load, LoadInput};
use crate::boundary::GhostWalls;
use crate::checkpoint::{CheckpointError, FluidState};
use crate::domain::{Domain, Vector};
use crate::error::SceneError;
use crate::free_surface::Treatment;
use crate::kernel::Kernel;
use crate::neighbours::{NeighbourError, NeighbourList, NeighbourSearch};
use crate::operators::{LaplacianForm, Sph};
use crate::parallel::InOrder;
use crate::particles::{Flags, Kind, ParticleError, Particles};
use crate::ppe::PressureSolveError;
use rayon::prelude::*;
use thiserror::Error;

/// The neighbour-list skin as a fraction of the kernel support.
pub const SKIN_FRACTION: f64 = 0.15;

/// Why a simulation could not be set up or stopped.
#[derive(Debug, Error)]
pub enum SimulationError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("step {step} (t = {time:.6} s): neighbour search failed: {source}")]
    Neighbours { step: u64, time: f64, source: NeighbourError },
    #[error("step {step}: {source}")]
    Particles { step: u64, source: ParticleError },
    #[error("step {step} (t = {time:.6} s): particle {particle} has a non-finite {field} ({value})")]
    NonFinite { step: u64, time: f64, particle: usize, field: &'static str, value: f64 },
    #[error("step {step} (t = {time:.6} s): particle {particle} has a density of {density:e} kg/m³, not positive (position {position:?})")]
    NonPositiveDensity { step: u64, time: f64, particle: usize, density: f64, position: Vec<f64> },
    #[error("step {step} (t = {time:.6} s): particle {particle} went through wall `{wall}` (position {position:?})")]
    WallPenetration { step: u64, time: f64, particle: usize, wall: String, position: Vec<f64> },
    #[error("step {step} (t = {time:.6} s): particle {particle} left the domain (position {position:?})")]
    LeftDomain { step: u64, time: f64, particle: usize, position: Vec<f64> },
    #[error("step {step} (t = {time:.6} s): the time step collapsed to {dt:e} s, below the floor {floor:e} s (guards.dt_floor_fraction of the first step's)")]
    TimeStepCollapsed { step: u64, time: f64, dt: f64, floor: f64 },
    #[error("step {step} (t = {time:.6} s): the kinetic energy {energy:e} J exceeds the bound {bound:e} J (guards.kinetic_energy_factor × ½ M u_ref²); fastest particle {particle} at {speed:e} m/s")]
    EnergyBound { step: u64, time: f64, energy: f64, bound: f64, particle: usize, speed: f64 },
    #[error("step {step} (t = {time:.6} s): particle {particle} has a velocity of {speed:e} m/s, above the bound {bound:e} m/s (guards.speed_factor × u_ref) at position {position:?}")]
    SpeedBound { step: u64, time: f64, particle: usize, speed: f64, bound: f64, position: Vec<f64> },
    #[error("`{key}`: {message}")]
    Setup { key: &'static str, message: String },
    #[error("step {step} (t = {time:.6} s): `physics.body_force_of_t` {message}")]
    BodyForce { step: u64, time: f64, message: String },
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("step {step} (t = {time:.6} s): pressure Poisson solve failed: {source}")]
    PressureSolve { step: u64, time: f64, source: PressureSolveError },
}

impl PressureSolveError {
    /// This failure as the error of the step `step` at `time` [s].
    pub(crate) fn at(self, step: u64, time: f64) -> SimulationError {
        SimulationError::PressureSolve { step, time, source: self }
    }
}

/// What every scheme shares: particles, walls, neighbour list, kernel and the fluid's
/// physical constants.
#[derive(Debug)]
pub struct World<const D: usize> {
    /// The scene's box (walls lie on its faces).
    pub domain: Domain<D>,
    /// The box the neighbour search covers: the domain grown by the ghost layer at walls.
    pub search_domain: Domain<D>,
    pub kernel: Kernel<D>,
    pub particles: Particles<D>,
    pub ghosts: Option<GhostWalls<D>>,
    pub neighbours: NeighbourList,
    pub(crate) search: NeighbourSearch<D>,
    /// Search radius minus kernel support [m].
    pub(crate) skin: f64,
    /// Fluid positions when the list was last built.
    pub(crate) position_at_build: Vec<Vector<D>>,
    /// Wall names by index in `ghosts.walls()`, then the bodies' (`bodies[k]`).
    pub(crate) wall_names: Vec<String>,
    /// Rest density ρ0 [kg/m³].
    pub rho0: f64,
    /// Kinematic viscosity ν [m²/s], if the scene is viscous.
    pub viscosity: Option<f64>,
    /// The Laplacian of the ISPH schemes' viscous term (`physics.viscous_laplacian`).
    pub viscous_laplacian: LaplacianForm,
    /// Body force per unit mass F [m/s²], if any.
    pub body_force: Option<Vector<D>>,
    /// The free-surface treatment, if the scene has a free surface (ISPH schemes).
    pub free_surface: Option<Treatment<D>>,
    /// Number of list rebuilds so far.
    pub rebuilds: u64,
    /// Fluid particles put back inside a wall they had crossed, so far
    /// ([`GhostWalls::put_back`]).
    pub wall_put_backs: u64,
    /// Groups of fluid particles the semi-implicit PPE found without a known pressure and
    /// grounded, summed over the steps ([`crate::ppe::SolveInfo::grounded_groups`]).
    pub ppe_grounded_groups: u64,
}

impl<const D: usize> World<D> {
    /// The SPH operators over the current positions and volumes of every particle (fluid and
    /// ghosts) and the neighbour list of the last search.
    pub fn sph(&self) -> Sph<'_, D> {
        Sph {
            domain: &self.domain,
            kernel: &self.kernel,
            neighbours: &self.neighbours,
            position: &self.particles.position,
            volume: &self.particles.volume,
        }
    }

    /// Whether every face of the domain is periodic or a wall: no free surface or open
    /// boundary fixes the pressure level.
    pub fn closed(&self) -> bool {
        let walls = self.ghosts.as_ref().map(|g| g.walls()).unwrap_or(&[]);
        (0..D).all(|axis| {
            self.domain.periodic()[axis]
                || [false, true].iter().all(|&max| walls.iter().any(|w| w.axis == axis && w.is_max_face == max))
        })
    }

    /// Volume-weighted mean pressure of the fluid [Pa].
    pub fn mean_fluid_pressure(&self) -> f64 {
        let fluid = self.particles.range(Kind::Fluid);
        let p = &self.particles;
        let total: f64 = p.volume[fluid.clone()].iter().sum();
        fluid.map(|i| p.pressure[i] * p.volume[i]).sum::<f64>() / total
    }

    /// Mean number of neighbours within the kernel support (the list also holds the skin).
    pub fn mean_neighbours_within_support(&self) -> f64 {
        let support_sq = self.kernel.support() * self.kernel.support();
        let n = self.neighbours.len();
        let p = &self.particles.position;
        let pairs: usize = (0..n)
            .into_par_iter()
            .map(|i| {
                let neighbours = self.neighbours.of(i);
                neighbours
                    .iter()
                    .filter(|&&j| self.domain.displacement(&p[i], &p[j as usize]).norm_squared() < support_sq)
                    .count()
            })
            .sum();
        if n > 0 {
            pairs as f64 / n as f64
        } else {
            0.0
        }
    }

    /// Number of fluid particles.
    pub fn fluid_count(&self) -> usize {
        self.particles.count(Kind::Fluid)
    }

    /// Sorts the fluid by cell, regenerates the ghosts and rebuilds the neighbour list at the
    /// current positions.
    pub(crate) fn rebuild(&mut self, step: u64, time: f64) -> Result<(), SimulationError> {
        let fluid = self.particles.range(Kind::Fluid);
        let order = self
            .search
            .cell_order(&self.particles.position[fluid])
            .map_err(|source| SimulationError::Neighbours { step, time, source })?;
        self.particles.permute(Kind::Fluid, &order).map_err(|source| SimulationError::Particles { step, source })?;
        if let Some(ghosts) = &mut self.ghosts {
            ghosts
                .generate(&mut self.particles, self.kernel.support() + self.skin)
                .map_err(|source| SimulationError::Particles { step, source })?;
        }
        self.build_list(step, time, None)?;
        // Fixed ghosts had no stencil when they were generated: set their states now.
        if self.ghosts.as_ref().is_some_and(GhostWalls::has_fixed) {
            self.update_ghosts();
        }
        Ok(())
    }

    /// Rebuilds the ghosts and list at `position_star` (fluid and ghost entries; ghost entries
    /// and the arrays' length are updated) without reordering the fluid.
    pub fn rebuild_at(
        &mut self,
        position_star: &mut Vec<Vector<D>>,
        step: u64,
        time: f64,
    ) -> Result<(), SimulationError> {
        let n_fluid = self.fluid_count();
        if let Some(ghosts) = &mut self.ghosts {
            ghosts.select(&position_star[..n_fluid], self.kernel.support() + self.skin);
            ghosts.attach(&mut self.particles).map_err(|source| SimulationError::Particles { step, source })?;
            position_star.resize(self.particles.len(), Vector::<D>::zeros());
            ghosts.update_positions(position_star, n_fluid);
        }
        self.build_list(step, time, Some(position_star))
    }

    fn build_list(&mut self, step: u64, time: f64, at: Option<&[Vector<D>]>) -> Result<(), SimulationError> {
        let positions = at.unwrap_or(&self.particles.position);
        let n_fluid = self.particles.count(Kind::Fluid);
        if let Err(source) = self.search.build(positions, n_fluid, &mut self.neighbours) {
            // A failed build leaves no list rather than one that indexes other particles.
            self.neighbours = NeighbourList::new();
            return Err(SimulationError::Neighbours { step, time, source });
        }
        if let Some(ghosts) = &mut self.ghosts {
            ghosts.gather_stencils(&self.search, n_fluid, positions);
        }
        self.position_at_build.clear();
        self.position_at_build.extend_from_slice(&positions[..n_fluid]);
        self.rebuilds += 1;
        Ok(())
    }

    /// Sets the fluid to `fluid` and rebuilds the ghosts and the neighbour list as they were
    /// built at `position_at_build` (both flattened, `D` values per particle), without
    /// reordering: the state a checkpoint was taken in.
    pub(crate) fn restore(&mut self, fluid: &FluidState, position_at_build: &[f64]) -> Result<(), SimulationError> {
        let n_fluid = self.fluid_count();
        let vectors =
            |values: &[f64]| -> Vec<Vector<D>> { values.chunks_exact(D).map(Vector::<D>::from_column_slice).collect() };
        let lengths = [
            fluid.position.len() / D,
            fluid.velocity.len() / D,
            fluid.mass.len(),
            fluid.density.len(),
            fluid.volume.len(),
            fluid.pressure.len(),
            fluid.flags.len(),
            fluid.id.len(),
            position_at_build.len() / D,
        ];
        if lengths.iter().any(|&n| n != n_fluid) || fluid.position.len() % D != 0 {
            return Err(CheckpointError::Mismatch {
                message: format!("the scene builds {n_fluid} fluid particles; the checkpoint holds {lengths:?}"),
            }
            .into());
        }
        self.particles.clear_ghosts();
        let p = &mut self.particles;
        p.position[..n_fluid].copy_from_slice(&vectors(&fluid.position));
        p.velocity[..n_fluid].copy_from_slice(&vectors(&fluid.velocity));
        p.mass[..n_fluid].copy_from_slice(&fluid.mass);
        p.density[..n_fluid].copy_from_slice(&fluid.density);
        p.volume[..n_fluid].copy_from_slice(&fluid.volume);
        p.pressure[..n_fluid].copy_from_slice(&fluid.pressure);
        for (flags, &bits) in p.flags[..n_fluid].iter_mut().zip(&fluid.flags) {
            *flags = Flags::from_bits(bits);
        }
        p.id[..n_fluid].copy_from_slice(&fluid.id);
        let mut at_build = vectors(position_at_build);
        if let Some(ghosts) = &mut self.ghosts {
            ghosts.select(&at_build, self.kernel.support() + self.skin);
            ghosts.attach(&mut self.particles).map_err(|source| SimulationError::Particles { step: 0, source })?;
            let first = self.particles.range(Kind::Ghost).start;
            at_build.resize(self.particles.len(), Vector::<D>::zeros());
            ghosts.update_positions(&mut at_build, first);
        }
        self.build_list(0, 0.0, Some(&at_build))
    }

    /// Whether the list is still valid for fluid positions `positions`: every particle has
    /// moved less than half the skin since the build.
    pub fn list_valid_for(&self, positions: &[Vector<D>]) -> bool {
        let limit = 0.25 * self.skin * self.skin;
        positions
            .par_iter()
            .zip(self.position_at_build.par_iter())
            .all(|(x, x0)| self.domain.displacement(x, x0).norm_squared() < limit)
    }

    /// Rebuilds (with sorting) when the current positions used the skin up.
    pub fn refresh(&mut self, step: u64, time: f64) -> Result<bool, SimulationError> {
        let n_fluid = self.fluid_count();
        if self.list_valid_for(&self.particles.position[..n_fluid]) {
            return Ok(false);
        }
        self.rebuild(step, time)?;
        Ok(true)
    }

    /// Refreshes the ghost positions and velocities from the fluid (start of a step).
    pub fn update_ghosts(&mut self) {
        if let Some(ghosts) = &mut self.ghosts {
            let first = self.particles.range(Kind::Ghost).start;
            ghosts.update_positions(&mut self.particles.position, first);
            ghosts.update_velocities(&mut self.particles.velocity, first);
            ghosts.update_pressures(&mut self.particles.pressure, &self.particles.position, first);
        }
    }

    /// The health check after a step, one parallel pass over the fluid: every position,
    /// velocity and pressure finite, every density positive (a weakly-compressible scheme
    /// integrates it, and a blow-up can take it through zero before any speed bound trips),
    /// every particle inside the search box and on the fluid side of every wall. Returns the
    /// fluid's kinetic energy `Σ ½ m |u|²` [J] (per unit depth in 2D) and its largest speed
    /// [m/s], which the caller bounds and the next time step uses.
    pub fn check_health(&self, step: u64, time: f64) -> Result<Health, SimulationError> {
        let fluid = self.particles.range(Kind::Fluid);
        let p = &self.particles;
        let walls = self.ghosts.as_ref().map(|g| g.walls()).unwrap_or(&[]);
        let (lo, hi) = (self.search_domain.min(), self.search_domain.max());
        // A NaN or an infinity anywhere makes the sum non-finite: one test for all fields.
        let healthy = |i: usize| {
            let (x, u) = (&p.position[i], &p.velocity[i]);
            (x.sum() + u.sum() + p.pressure[i]).is_finite()
                && p.density[i] > 0.0
                && (0..D).all(|a| x[a] >= lo[a] && x[a] < hi[a])
                && walls.iter().all(|wall| wall.distance(x) >= 0.0)
        };
        let (energy, speed_sq, bad) = fluid.clone().into_par_iter().fold_in_order(
            || (0.0, 0.0f64, usize::MAX),
            |(energy, speed_sq, bad), i| {
                let u2 = p.velocity[i].norm_squared();
                let bad = if bad == usize::MAX && !healthy(i) { i } else { bad };
                (energy + 0.5 * p.mass[i] * u2, speed_sq.max(u2), bad)
            },
            |a, b| (a.0 + b.0, a.1.max(b.1), a.2.min(b.2)),
        );
        if bad != usize::MAX {
            return Err(self.diagnose(bad, step, time));
        }
        Ok(Health { kinetic_energy: energy, max_speed: speed_sq.sqrt() })
    }

    /// What is wrong with fluid particle `i`, which failed the health check.
    fn diagnose(&self, i: usize, step: u64, time: f64) -> SimulationError {
        let p = &self.particles;
        let position = || p.position[i].iter().copied().collect::<Vec<f64>>();
        let non_finite = [
            ("position", p.position[i].iter().copied().find(|v| !v.is_finite())),
            ("velocity", p.velocity[i].iter().copied().find(|v| !v.is_finite())),
            ("pressure", Some(p.pressure[i]).filter(|v| !v.is_finite())),
            ("density", Some(p.density[i]).filter(|v| !v.is_finite())),
        ];
        if let Some((field, Some(value))) = non_finite.into_iter().find(|(_, v)| v.is_some()) {
            return SimulationError::NonFinite { step, time, particle: i, field, value };
        }
        if p.density[i] <= 0.0 {
            return SimulationError::NonPositiveDensity {
                step,
                time,
                particle: i,
                density: p.density[i],
                position: position(),
            };
        }
        let walls = self.ghosts.as_ref().map(|g| g.walls()).unwrap_or(&[]);
        if let Some(w) = walls.iter().position(|wall| wall.distance(&p.position[i]) < 0.0) {
            return SimulationError::WallPenetration {
                step,
                time,
                particle: i,
                wall: self.wall_names[w].to_string(),
                position: position(),
            };
        }
        SimulationError::LeftDomain { step, time, particle: i, position: position() }
    }

    /// The first pair of fluid particles closer than `1e-6 Δx` (two particles at one
    /// position: every pair term of SPH divides by their distance).
    pub(crate) fn coincident_pair(&self, dx: f64) -> Option<(usize, usize)> {
        let n_fluid = self.fluid_count();
        let limit_sq = (1e-6 * dx) * (1e-6 * dx);
        let p = &self.particles.position;
        (0..n_fluid).into_par_iter().find_map_first(|i| {
            self.neighbours.of(i).iter().map(|&j| j as usize).find_map(|j| {
                (j != i && j < n_fluid && self.domain.displacement(&p[i], &p[j]).norm_squared() < limit_sq)
                    .then_some((i.min(j), i.max(j)))
            })
        })
    }

    /// The force on each body at the current state: the ghosts are refreshed from
    /// the fluid (positions, velocities, pressures) and [`loads::loads`] summed over the neighbour list.
    pub fn body_loads(&mut self, background_pressure: Option<f64>) -> Vec<Load<D>> {
        self.update_ghosts();
        let Some(ghosts) = &self.ghosts else { return Vec::new() };
        let particles = &self.particles;
        let sph = self.sph();
        loads::loads(&LoadInput {
            sph,
            mass: &particles.mass,
            pressure: &particles.pressure,
            velocity: &particles.velocity,
            ghosts,
            n_fluid: self.fluid_count(),
            rho0: self.rho0,
            viscosity: self.viscosity,
            background_pressure: background_pressure.unwrap_or(0.0),
        })
    }
}

/// What the health check measured (see [`World::check_health`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Health {
    /// `Σ ½ m |u|²` over the fluid [J] (per unit depth in 2D).
    pub kinetic_energy: f64,
    /// Largest fluid speed [m/s].
    pub max_speed: f64,
}
