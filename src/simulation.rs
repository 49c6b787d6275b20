//! A simulation: the world of a scene ([`crate::world`], built by [`crate::setup`]), its
//! scheme, and the time loop around them.

use crate::boundary::{DampingZone, Load};
use crate::checkpoint::{Checkpoint, CheckpointError, Counters, FluidState};
use crate::config::{FluidSource, Scene};
use crate::domain::Vector;
use crate::expression::{vector_at, Expression};
use crate::particles::Kind;
use crate::schemes::jacobi_lag::JacobiLagError;
use crate::schemes::{Planned, StepContext, Steps};
use crate::setup;
use crate::stages::{Stage, StageTimer};
use crate::world::{Health, SimulationError, World};
use rayon::prelude::*;

/// The stages of a step: the time step, the scheme's plan, then the time loop's own (damping
/// zone, end-of-step put-back at walls, health check, list refresh, body loads) in the order
/// [`Simulation::advance`] runs them.
fn loop_stages<const D: usize>(
    world: &World<D>,
    scheme: &dyn crate::schemes::Scheme<D>,
    damping_zone: bool,
    bodies: bool,
) -> Vec<Stage> {
    let mut stages = vec![Stage::TimeStep];
    stages.extend(scheme.plan());
    if damping_zone {
        stages.push(Stage::DampingZone);
    }
    if world.ghosts.is_some() {
        stages.push(Stage::Integrate);
    }
    stages.extend([Stage::HealthCheck, Stage::NeighbourSearch]);
    if bodies {
        stages.push(Stage::BodyLoads);
    }
    stages
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    pub step: u64,
    /// Time at the end of the step [s].
    pub time: f64,
    pub dt: f64,
    /// Largest fluid speed at the end of the step [m/s].
    pub max_speed: f64,
    /// Neighbour-list passes this step.
    pub passes: u32,
}

/// A simulation of one scene.
#[derive(Debug)]
pub struct Simulation<const D: usize> {
    pub scene: Scene,
    pub world: World<D>,
    scheme: Box<dyn crate::schemes::Scheme<D>>,
    /// The stages of a step: the time loop's around the scheme's plan.
    stages: Vec<Stage>,
    pub timer: StageTimer,
    pub time: f64,
    pub step: u64,
    velocity_floor: Option<f64>,
    /// The kinetic-energy guard `guards.kinetic_energy_factor × ½ M u_ref²` [J] and the speed
    /// guard `guards.speed_factor × u_ref` [m/s], when the scene has a reference speed.
    energy_bound: Option<f64>,
    speed_bound: Option<f64>,
    /// What the health check measured after the last step (`None` before the first).
    health: Option<Health>,
    /// Δt of the first step [s] (the time-step floor is a fraction of it).
    first_dt: Option<f64>,
    /// Sum, min and max of Δt over the steps so far.
    dt_sum: f64,
    dt_min: f64,
    dt_max: f64,
    passes: u64,
    damping_zone: Option<DampingZone<D>>,
    /// The force on each body at the end of the last step (empty without bodies).
    pub loads: Vec<Load<D>>,
    /// The rate of momentum the damping zone gave the fluid in the last step [N] (per unit
    /// depth in 2D): in a steady stream past a body, the body's drag.
    pub damping_force: Vector<D>,
    /// `physics.body_force_of_t`, parsed: the body force is set from it before each step.
    body_force_of_t: Option<Vec<Expression>>,
}

impl<const D: usize> Simulation<D> {
    /// Builds the particles, walls, neighbour list and scheme of a validated scene.
    pub fn new(scene: &Scene) -> Result<Self, SimulationError> {
        scene.validate()?;
        let world = setup::world::<D>(scene)?;
        Self::build(scene, world, |world, velocity_floor| setup::scheme(scene, world, velocity_floor))
    }

    /// The simulation of `scene` with the fluid particles `fluid` made in code in place of
    /// `fluid.blocks` (which must be `[]`): the scene gives the domain, walls, kernel, physics
    /// and scheme, `fluid.density` the particles' density (and so, with their volumes, their
    /// masses). Whether the fluid fills the domain, and so has a free surface, is judged from
    /// the particles' total volume.
    pub fn from_particles(scene: &Scene, fluid: &setup::FluidParticles<D>) -> Result<Self, SimulationError> {
        scene.validate_for(FluidSource::Particles { volume: fluid.volume.iter().sum() })?;
        let world = setup::world_from(scene, setup::fluid_from_particles(scene, fluid)?)?;
        Self::build(scene, world, |world, velocity_floor| setup::scheme(scene, world, velocity_floor))
    }

    /// The simulation of `scene` stepped by a scheme of the caller's own: `state` builds its
    /// state from the world (particles, walls, kernel), and its plan is built from that. The
    /// scene's `[scheme]` is validated as for [`Simulation::new`] but not used.
    pub fn with_scheme<S: Steps<D>>(
        scene: &Scene,
        state: impl FnOnce(&mut World<D>) -> S,
    ) -> Result<Self, SimulationError> {
        scene.validate()?;
        let world = setup::world::<D>(scene)?;
        Self::build(scene, world, |world, _| {
            let state = state(world);
            Ok(Box::new(Planned::new(state, world)))
        })
    }

    /// The simulation around `world` (built from the validated `scene`).
    fn build(
        scene: &Scene,
        mut world: World<D>,
        scheme: impl FnOnce(&mut World<D>, Option<f64>) -> Result<Box<dyn crate::schemes::Scheme<D>>, SimulationError>,
    ) -> Result<Self, SimulationError> {
        let velocity_floor = scene.time.velocity_floor.or_else(|| {
            let initial = world.particles.velocity[world.particles.range(Kind::Fluid)]
                .iter()
                .map(|u| u.norm())
                .fold(0.0, f64::max);
            let walls = scene
                .walls
                .faces()
                .iter()
                .filter_map(|(_, _, w, _)| w.velocity.as_ref())
                .map(|v| v.iter().map(|c| c * c).sum::<f64>().sqrt())
                .fold(0.0, f64::max);
            let stream = scene
                .damping_zone
                .as_ref()
                .map(|zone| zone.velocity.iter().map(|c| c * c).sum::<f64>().sqrt())
                .unwrap_or(0.0);
            let longest = world.domain.lengths().max();
            let gravity = world.body_force.map(|f| (f.norm() * longest).sqrt()).unwrap_or(0.0);
            let floor = initial.max(walls).max(stream).max(gravity);
            (floor > 0.0).then_some(floor)
        });
        let scheme = scheme(&mut world, velocity_floor)?;
        let damping_zone = scene.damping_zone.as_ref().map(|zone| zone.zone::<D>());
        let stages = loop_stages(&world, scheme.as_ref(), damping_zone.is_some(), !scene.bodies.is_empty());
        if velocity_floor.is_none() && world.viscosity.is_none() && scene.time.dt.is_none() {
            return Err(SimulationError::Setup {
                key: "time.velocity_floor",
                message: "the fluid starts at rest with no wall speed, body force or viscosity: give time.velocity_floor or time.dt".into(),
            });
        }
        let body_force_of_t = match &scene.physics.body_force_of_t {
            Some(components) => Some(
                Expression::parse_each(components, &["t"])
                    .map_err(|(_, message)| SimulationError::Setup { key: "physics.body_force_of_t", message })?,
            ),
            None => None,
        };
        let fluid_mass: f64 = world.particles.mass[world.particles.range(Kind::Fluid)].iter().sum();
        let energy_bound = velocity_floor.map(|u| scene.guards.kinetic_energy_factor * 0.5 * fluid_mass * u * u);
        let speed_bound = velocity_floor.map(|u| scene.guards.speed_factor * u);
        Ok(Self {
            scene: scene.clone(),
            world,
            scheme,
            stages,
            timer: StageTimer::new(),
            time: 0.0,
            step: 0,
            velocity_floor,
            energy_bound,
            speed_bound,
            health: None,
            first_dt: None,
            dt_sum: 0.0,
            dt_min: f64::INFINITY,
            dt_max: 0.0,
            passes: 0,
            damping_zone,
            loads: Vec::new(),
            damping_force: Vector::<D>::zeros(),
            body_force_of_t,
        })
    }

    /// The scheme: its plan, what it reports, and its state
    /// (`state` on [`crate::schemes::Scheme`]).
    pub fn scheme(&self) -> &dyn crate::schemes::Scheme<D> {
        self.scheme.as_ref()
    }

    /// Switches the ISPH scheme's Jacobi-lag measurement on every `every` steps, or off
    /// ([`crate::schemes::Steps::measure_lag`]); the plan gains or loses its measurement stage.
    pub fn measure_lag(&mut self, every: Option<u64>) -> Result<(), JacobiLagError> {
        self.scheme.measure_lag(every, &self.world)?;
        self.stages =
            loop_stages(&self.world, self.scheme.as_ref(), self.damping_zone.is_some(), !self.scene.bodies.is_empty());
        Ok(())
    }

    /// The stages each step runs, in order: the time loop's around the scheme's plan (only
    /// those the scene's effects call for). A stage may appear twice (ghosts at `r^n` and `r*`).
    pub fn stages(&self) -> &[Stage] {
        &self.stages
    }

    /// What the health check measured after the last step (`None` before the first step).
    pub fn health(&self) -> Option<&Health> {
        self.health.as_ref()
    }

    /// The kinetic-energy bound of the health check [J], if the scene has a reference speed.
    pub fn energy_bound(&self) -> Option<f64> {
        self.energy_bound
    }

    /// Largest fluid speed [m/s] (measured by the last step's health check).
    pub fn max_speed(&self) -> f64 {
        if let Some(health) = &self.health {
            return health.max_speed;
        }
        let p = &self.world.particles;
        p.velocity[p.range(Kind::Fluid)].par_iter().map(|u| u.norm_squared()).reduce(|| 0.0, f64::max).sqrt()
    }

    /// The time step of eq 24–25 and the body-force limit (or the scene's fixed Δt) [s]; for
    /// WCSPH the convective limit uses the signal speed `c0 + u_max`.
    pub fn time_step(&self) -> f64 {
        let t = &self.scene.time;
        if let Some(dt) = t.dt {
            return dt;
        }
        let h = self.world.kernel.h();
        let mut dt = f64::INFINITY;
        let speed = match self.scheme.sound_speed() {
            Some(c0) => c0 + self.max_speed(),
            None => self.max_speed().max(self.velocity_floor.unwrap_or(0.0)),
        };
        if speed > 0.0 {
            dt = dt.min(t.cfl * h / speed);
        }
        if let Some(nu) = self.world.viscosity {
            dt = dt.min(t.cfl_viscous * h * h / nu);
        }
        if let Some(force) = self.world.body_force {
            dt = dt.min(t.cfl_force * (h / force.norm()).sqrt());
        }
        dt
    }

    /// Advances one step (the last two steps are adjusted to end exactly at `time.end`).
    ///
    /// The step runs on a thread of rayon's pool: called from outside it (a test's thread, a
    /// program's main thread), the step is handed to the pool once, instead of each of its
    /// parallel loops being handed over and waited for (about twenty a step, each a wake-up of a
    /// worker, which on a busy machine cost several times a small scene's arithmetic). Inside a
    /// pool (`ThreadPool::install`, or a pool built with `use_current_thread`) it runs in place.
    pub fn advance(&mut self) -> Result<StepInfo, SimulationError> {
        rayon::scope(|_| self.advance_in_pool())
    }

    fn advance_in_pool(&mut self) -> Result<StepInfo, SimulationError> {
        let step = self.step + 1;
        let start = std::time::Instant::now();
        if let Some(components) = &self.body_force_of_t {
            let force = vector_at::<D>(components, &[self.time]).map_err(|message| SimulationError::BodyForce {
                step,
                time: self.time,
                message,
            })?;
            self.world.body_force = Some(force);
            if let Some(ghosts) = &mut self.world.ghosts {
                ghosts.set_hydrostatic_gradient(Some(force * self.world.rho0));
            }
        }
        let mut dt = self.time_step();
        self.timer.add(Stage::TimeStep, start.elapsed().as_secs_f64());
        // The run ends exactly at `time.end`. A remainder between one and two steps is split
        // into two equal steps rather than a full step and a sliver: a step much shorter than
        // the others is not harmless (the ISPH_DI source scales as 1/Δt², and a last step 67×
        // shorter than the rest put 10⁷ Pa into a tank at rest).
        let floor = self.first_dt.map(|first| first * self.scene.guards.dt_floor_fraction).unwrap_or(0.0);
        if !dt.is_finite() || dt <= floor {
            return Err(SimulationError::TimeStepCollapsed { step, time: self.time, dt, floor });
        }
        self.first_dt.get_or_insert(dt);
        let remaining = self.scene.time.end - self.time;
        dt = if remaining <= dt {
            remaining
        } else if remaining < 2.0 * dt {
            0.5 * remaining
        } else {
            dt
        };
        let context = StepContext { step, time: self.time, dt };
        let passes = self.scheme.step(&mut self.world, &mut self.timer, &context)?;
        self.time += dt;
        self.step = step;
        self.dt_sum += dt;
        self.dt_min = self.dt_min.min(dt);
        self.dt_max = self.dt_max.max(dt);
        self.passes += passes as u64;
        let (world, time) = (&mut self.world, self.time);
        if let Some(zone) = &self.damping_zone {
            let particles = &mut world.particles;
            let fluid = particles.range(Kind::Fluid);
            let added = self.timer.time(Stage::DampingZone, || {
                let mass = &particles.mass[fluid.clone()];
                zone.apply(&particles.position[fluid.clone()], &mut particles.velocity[fluid], mass, dt)
            });
            self.damping_force = added / dt;
        }
        if let Some(ghosts) = &world.ghosts {
            let particles = &mut world.particles;
            let n_fluid = particles.count(Kind::Fluid);
            let put_back = self.timer.time(Stage::Integrate, || {
                ghosts.put_back(&mut particles.position[..n_fluid], &mut particles.velocity[..n_fluid])
            });
            world.wall_put_backs += put_back as u64;
        }
        self.health = None;
        let health = self.timer.time(Stage::HealthCheck, || world.check_health(step, time))?;
        let fastest = || {
            let p = &world.particles;
            p.range(Kind::Fluid).max_by(|&a, &b| p.velocity[a].norm().total_cmp(&p.velocity[b].norm())).unwrap_or(0)
        };
        if let Some(bound) = self.speed_bound.filter(|&bound| health.max_speed > bound) {
            let particle = fastest();
            return Err(SimulationError::SpeedBound {
                step,
                time,
                particle,
                speed: health.max_speed,
                bound,
                position: world.particles.position[particle].iter().copied().collect(),
            });
        }
        if let Some(bound) = self.energy_bound.filter(|&bound| health.kinetic_energy > bound) {
            return Err(SimulationError::EnergyBound {
                step,
                time,
                energy: health.kinetic_energy,
                bound,
                particle: fastest(),
                speed: health.max_speed,
            });
        }
        self.health = Some(health);
        self.timer.time(Stage::NeighbourSearch, || world.refresh(step, time))?;
        if !self.scene.bodies.is_empty() {
            let background = self.scene.stabilisation.background_pressure;
            self.loads = self.timer.time(Stage::BodyLoads, || world.body_loads(background));
        }
        Ok(StepInfo { step, time: self.time, dt, max_speed: health.max_speed, passes })
    }

    /// Whether the run has reached `time.end`.
    pub fn finished(&self) -> bool {
        self.time >= self.scene.time.end * (1.0 - 1e-12)
    }

    /// The state to continue this run from; `wall_seconds` is the run's wall time so far.
    pub fn checkpoint(&self, wall_seconds: f64) -> Checkpoint {
        let p = &self.world.particles;
        let fluid = p.range(Kind::Fluid);
        let flatten = |values: &[Vector<D>]| values.iter().flat_map(|v| v.iter().copied()).collect::<Vec<f64>>();
        let (stage_seconds, stage_calls) = self.timer.totals();
        Checkpoint {
            exisph_version: env!("CARGO_PKG_VERSION").to_string(),
            dimension: D,
            scene: toml::to_string(&self.scene).unwrap_or_default(),
            counters: Counters {
                step: self.step,
                time: self.time,
                dt_sum: self.dt_sum,
                dt_min: self.dt_min,
                dt_max: self.dt_max,
                first_dt: self.first_dt,
                passes: self.passes,
                rebuilds: self.world.rebuilds,
                wall_put_backs: self.world.wall_put_backs,
                ppe_grounded_groups: self.world.ppe_grounded_groups,
                wall_seconds,
                stage_seconds,
                stage_calls,
            },
            fluid: FluidState {
                position: flatten(&p.position[fluid.clone()]),
                velocity: flatten(&p.velocity[fluid.clone()]),
                mass: p.mass[fluid.clone()].to_vec(),
                density: p.density[fluid.clone()].to_vec(),
                volume: p.volume[fluid.clone()].to_vec(),
                pressure: p.pressure[fluid.clone()].to_vec(),
                flags: p.flags[fluid.clone()].iter().map(|f| f.bits()).collect(),
                id: p.id[fluid].to_vec(),
            },
            position_at_build: flatten(&self.world.position_at_build),
        }
    }

    /// The simulation of `scene` continued from `checkpoint`. `scene` may differ from the
    /// checkpoint's only in `time.end`, `output` and `guards` (a run is continued further, or
    /// with other outputs); any other difference is an error naming the section.
    pub fn restore(scene: &Scene, checkpoint: &Checkpoint) -> Result<Self, SimulationError> {
        let mismatch = |message: String| SimulationError::Checkpoint(CheckpointError::Mismatch { message });
        if checkpoint.dimension != D {
            return Err(mismatch(format!("it is {}D, the scene {D}D", checkpoint.dimension)));
        }
        let mut written: Scene = toml::from_str(&checkpoint.scene)
            .map_err(|e| mismatch(format!("its scene does not parse as a scene of this version: {e}")))?;
        written.time.end = scene.time.end;
        written.output = scene.output.clone();
        written.guards = scene.guards;
        if &written != scene {
            let sections = |s: &Scene| match toml::Value::try_from(s) {
                Ok(toml::Value::Table(table)) => table,
                _ => toml::Table::new(),
            };
            let (ours, theirs) = (sections(scene), sections(&written));
            let differing: Vec<&str> = ours
                .keys()
                .chain(theirs.keys())
                .filter(|k| ours.get(*k) != theirs.get(*k))
                .map(|k| k.as_str())
                .collect();
            return Err(mismatch(format!(
                "it was written for another scene (differing: {}); only time.end, output and guards may change",
                differing.join(", ")
            )));
        }
        // A run of particles made in code (no blocks) is rebuilt from the checkpoint's own
        // particles, with the volumes they started with (`m/ρ0`); the restore then sets every
        // field as it was.
        let mut simulation = if scene.fluid.blocks.is_empty() {
            let f = &checkpoint.fluid;
            let vectors = |values: &[f64]| values.chunks_exact(D).map(Vector::<D>::from_column_slice).collect();
            let fluid = setup::FluidParticles {
                position: vectors(&f.position),
                velocity: vectors(&f.velocity),
                volume: f.mass.iter().map(|m| m / scene.fluid.density).collect(),
                pressure: f.pressure.clone(),
            };
            Self::from_particles(scene, &fluid)?
        } else {
            Self::new(scene)?
        };
        simulation.world.restore(&checkpoint.fluid, &checkpoint.position_at_build)?;
        let c = &checkpoint.counters;
        simulation.step = c.step;
        simulation.time = c.time;
        (simulation.dt_sum, simulation.dt_min, simulation.dt_max) = (c.dt_sum, c.dt_min, c.dt_max);
        simulation.first_dt = c.first_dt;
        simulation.passes = c.passes;
        simulation.world.rebuilds = c.rebuilds;
        simulation.world.wall_put_backs = c.wall_put_backs;
        simulation.world.ppe_grounded_groups = c.ppe_grounded_groups;
        simulation.timer = StageTimer::from_totals(&c.stage_seconds, &c.stage_calls)
            .ok_or_else(|| mismatch("its stage timings are not one per stage of this version".into()))?;
        Ok(simulation)
    }

    /// Mean, smallest and largest Δt so far [s].
    pub fn dt_stats(&self) -> (f64, f64, f64) {
        let mean = if self.step > 0 { self.dt_sum / self.step as f64 } else { 0.0 };
        (mean, self.dt_min, self.dt_max)
    }

    /// Mean neighbour-list passes per step.
    pub fn passes_per_step(&self) -> f64 {
        if self.step > 0 {
            self.passes as f64 / self.step as f64
        } else {
            0.0
        }
    }
}
