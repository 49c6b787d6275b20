//! Setup: a validated scene turned into a [`World`] — the box, the kernel, the fluid on its
//! lattice (cut around bodies, fitted to their surfaces), the walls and their ghosts, the
//! neighbour list — and into the scheme its `[scheme]` declares.

use crate::boundary::{Body, BodySpec, GhostWalls, PlanarWall, Shape, WallCondition};
use crate::config::{InitialPressure, InitialVelocity, Scene, SceneError, ShiftCorrection, WallGhosts};
use crate::domain::{Domain, Vector};
use crate::error::invalid;
use crate::expression::{vector_at, Expression};
use crate::free_surface::Treatment;
use crate::geometry::surface::Surface;
use crate::geometry::Solid;
use crate::kernel::Kernel;
use crate::lattice;
use crate::neighbours::{NeighbourList, NeighbourSearch};
use crate::particles::{Kind, ParticleInit, Particles};
use crate::schemes::Shared;
use crate::stabilisation::Shifting;
use crate::world::{SimulationError, World, SKIN_FRACTION};
use std::sync::Arc;

/// Layers of fluid particles fitted to a body's surface at t = 0 (they cover the ghost layer,
/// kernel support plus skin, about 3 Δx at h = 1.3 Δx); see [`crate::boundary::bodies::Shape::fitted_layers`].
pub const BODY_FITTED_LAYERS: usize = 4;

/// How far from a polygon's or mesh's bounding box its signed distance is exact, in smoothing
/// lengths: beyond every kernel support and ghost layer (at most 3 h plus the skin).
const BODY_EXACT_REACH: f64 = 6.0;

/// What a scene builds: the box, the kernel and the initial particles.
#[derive(Debug, Clone)]
pub struct Setup<const D: usize> {
    pub domain: Domain<D>,
    pub kernel: Kernel<D>,
    pub particles: Particles<D>,
}

/// The box and kernel of `scene` in `D` dimensions (`D` must equal `dimension`), no particles.
fn empty_fluid<const D: usize>(scene: &Scene) -> Result<Setup<D>, SceneError> {
    if D != scene.dimension {
        return Err(invalid("dimension", format!("scene is {}D but was built as {D}D", scene.dimension)));
    }
    let to_vector = |v: &[f64]| Vector::<D>::from_iterator(v.iter().copied());
    let periodic = scene.periodic();
    let domain =
        Domain::new(to_vector(&scene.domain.min), to_vector(&scene.domain.max), std::array::from_fn(|a| periodic[a]))
            .map_err(|e| invalid("domain", e.to_string()))?;
    let kernel = Kernel::new(scene.kernel, scene.h()).map_err(|e| invalid("resolution", e.to_string()))?;
    Ok(Setup { domain, kernel, particles: Particles::new() })
}

/// Builds the box, kernel and initial fluid particles in `D` dimensions
/// (`D` must equal `dimension`).
pub fn fluid<const D: usize>(scene: &Scene) -> Result<Setup<D>, SceneError> {
    if scene.fluid.blocks.is_empty() {
        return Err(invalid(
            "fluid.blocks",
            "needs at least one block (a scene without blocks is for particles made in code: \
             Simulation::from_particles)",
        ));
    }
    let Setup { domain, kernel, .. } = empty_fluid(scene)?;
    let to_vector = |v: &[f64]| Vector::<D>::from_iterator(v.iter().copied());
    let dx = scene.resolution.dx;
    let rho0 = scene.fluid.density;
    let mass = rho0 * dx.powi(D as i32);
    let mut particles = Particles::new();
    // Next to a body the fluid starts on layers fitted to its surface, the lattice beyond.
    let bodies = scene
        .bodies
        .iter()
        .enumerate()
        .map(|(k, b)| body::<D>(b, k, scene).map(|b| b.shape))
        .collect::<Result<Vec<_>, _>>()?;
    // A box has no fitted layers: the lattice is kept to its points half a spacing or more
    // off the faces, as next to a planar wall. A polygon's or mesh's fixed ghosts continue the
    // fluid's lattice inside it, so the fluid keeps every point outside.
    let lattice_from = |body: &Shape<D>| match body {
        Shape::Ball { .. } => (BODY_FITTED_LAYERS as f64 + 0.25) * dx,
        Shape::Cuboid { .. } => (0.5 - 1e-9) * dx,
        Shape::Surface { .. } => 0.0,
    };
    let fields = InitialFields::parse(scene)?;
    for (b, block) in scene.fluid.blocks.iter().enumerate() {
        let solid = block.solid::<D>().map_err(|e| invalid(format!("fluid.blocks[{b}]"), e.to_string()))?;
        let (min, max) = solid.bounds();
        let mut points = lattice::regular(&min, &max, dx);
        // A box's lattice is its own points (the last row may sit on `max` when the length is
        // an odd number of half spacings); any other solid keeps the points inside it.
        let in_solid = |x: &Vector<D>| matches!(solid, Solid::Box { .. }) || solid.contains(x);
        points.retain(|x| in_solid(x) && bodies.iter().all(|body| body.signed_distance(x) > lattice_from(body)));
        for body in &bodies {
            let fitted = body.fitted_layers(dx, BODY_FITTED_LAYERS);
            points.extend(fitted.into_iter().filter(|x| solid.contains(x)));
        }
        if points.is_empty() {
            return Err(invalid(format!("fluid.blocks[{b}]"), format!("holds no particle at dx = {dx}")));
        }
        for position in points {
            let (velocity, pressure) = initial_state(scene, &fields, &position, &to_vector)?;
            let init = ParticleInit { position, velocity, mass, density: rho0, pressure };
            particles.push(Kind::Fluid, init).map_err(|e| invalid(format!("fluid.blocks[{b}]"), e.to_string()))?;
        }
    }
    Ok(Setup { domain, kernel, particles })
}

/// What the initial state needs beyond the scene, worked out once for all particles: the
/// fields a scene writes as expressions, parsed, and the body force at t = 0 [m/s²].
struct InitialFields {
    velocity: Option<Vec<Expression>>,
    pressure: Option<Expression>,
    body_force: Vec<f64>,
}

impl InitialFields {
    fn parse(scene: &Scene) -> Result<Self, SceneError> {
        let variables = scene.position_variables();
        let velocity = match &scene.fluid.initial_velocity {
            InitialVelocity::Expression { u } => Some(
                Expression::parse_each(u, variables)
                    .map_err(|(a, e)| invalid(format!("fluid.initial_velocity.u[{a}]"), e))?,
            ),
            _ => None,
        };
        let pressure = match &scene.fluid.initial_pressure {
            InitialPressure::Expression { p } => {
                Some(Expression::parse(p, variables).map_err(|e| invalid("fluid.initial_pressure.p", e))?)
            }
            _ => None,
        };
        Ok(Self { velocity, pressure, body_force: scene.body_force_at_start().unwrap_or_default() })
    }
}

/// Velocity [m/s] and pressure [Pa] at `x` at t = 0.
fn initial_state<const D: usize>(
    scene: &Scene,
    fields: &InitialFields,
    x: &Vector<D>,
    to_vector: &dyn Fn(&[f64]) -> Vector<D>,
) -> Result<(Vector<D>, f64), SceneError> {
    let rho0 = scene.fluid.density;
    let length = scene.domain.max[0] - scene.domain.min[0];
    let k = 2.0 * std::f64::consts::PI / length;
    let (xs, ys) = (x[0] - scene.domain.min[0], x[1] - scene.domain.min[1]);
    let velocity = match &scene.fluid.initial_velocity {
        InitialVelocity::Rest => Vector::<D>::zeros(),
        InitialVelocity::Uniform { velocity } => to_vector(velocity),
        InitialVelocity::TaylorGreen { amplitude } => {
            let mut u = Vector::<D>::zeros();
            u[0] = -amplitude * (k * xs).cos() * (k * ys).sin();
            u[1] = amplitude * (k * xs).sin() * (k * ys).cos();
            u
        }
        InitialVelocity::Expression { .. } => {
            vector_at::<D>(fields.velocity.as_deref().unwrap_or(&[]), x.as_slice())
                .map_err(|e| invalid("fluid.initial_velocity.u", format!("{e} (at x = {x:?})")))?
        }
    };
    let pressure = match &scene.fluid.initial_pressure {
        InitialPressure::Zero => 0.0,
        InitialPressure::Hydrostatic { reference } => {
            let force = to_vector(&fields.body_force);
            rho0 * force.dot(&(x - to_vector(reference)))
        }
        InitialPressure::TaylorGreen => {
            let amplitude = match scene.fluid.initial_velocity {
                InitialVelocity::TaylorGreen { amplitude } => amplitude,
                _ => 0.0,
            };
            -rho0 * amplitude * amplitude / 4.0 * ((2.0 * k * xs).cos() + (2.0 * k * ys).cos())
        }
        InitialPressure::Expression { .. } => match &fields.pressure {
            Some(expression) => expression
                .eval(x.as_slice())
                .map_err(|e| invalid("fluid.initial_pressure.p", format!("{e} (at x = {x:?})")))?,
            None => 0.0,
        },
    };
    Ok((velocity, pressure))
}

/// Body `spec` in `D` dimensions, in `scene` (a box's faces and a polygon's or mesh's facets
/// on its walls closed); an STL body's file is read (an error names `bodies[k].file`, `k` its
/// index).
pub fn body<const D: usize>(spec: &BodySpec, k: usize, scene: &Scene) -> Result<Body<D>, SceneError> {
    let to_vector = |v: &[f64]| Vector::<D>::from_iterator(v.iter().copied());
    let faces = scene.walls.faces();
    let on_wall = |a: usize, is_max: bool, value: f64| {
        let tolerance = 1e-9 * (scene.domain.max[a] - scene.domain.min[a]);
        let face = if is_max { scene.domain.max[a] } else { scene.domain.min[a] };
        (value - face).abs() <= tolerance && faces.iter().any(|&(axis, m, _, _)| axis == a && m == is_max)
    };
    let closed = |facet: &[Vector<D>]| {
        (0..D).any(|a| [false, true].into_iter().any(|m| facet.iter().all(|v| on_wall(a, m, v[a]))))
    };
    let surface_body = |surface: Surface<D>, condition: WallCondition| {
        let surface = surface.closing(|facet| closed(facet));
        let (reach, origin) = (BODY_EXACT_REACH * scene.h(), to_vector(&scene.domain.min));
        Body { shape: Shape::Surface { surface: Arc::new(surface), reach, origin }, condition }
    };
    Ok(match spec {
        BodySpec::Circle { centre, radius, condition } | BodySpec::Sphere { centre, radius, condition } => {
            Body { shape: Shape::Ball { centre: to_vector(centre), radius: *radius }, condition: *condition }
        }
        BodySpec::Box { min, max, condition } => {
            let closed = std::array::from_fn(|a| [on_wall(a, false, min[a]), on_wall(a, true, max[a])]);
            Body { shape: Shape::Cuboid { min: to_vector(min), max: to_vector(max), closed }, condition: *condition }
        }
        BodySpec::Polygon { vertices, condition } => {
            let vertices: Vec<_> = vertices.iter().map(|v| to_vector(v)).collect();
            surface_body(Surface::polygon(&vertices), *condition)
        }
        BodySpec::Stl { file, scale, offset, condition } => {
            let surface = crate::geometry::stl::read::<D>(file, *scale, offset)
                .map_err(|e| invalid(format!("bodies[{k}].file"), e.to_string()))?;
            surface_body(surface, *condition)
        }
    })
}
/// The world of a validated scene: its fluid, walls, ghosts and first neighbour list.
pub fn world<const D: usize>(scene: &Scene) -> Result<World<D>, SimulationError> {
    world_from(scene, fluid::<D>(scene)?)
}

/// Fluid particles made in code, for [`crate::simulation::Simulation::from_particles`]: one
/// entry per particle in each field. Masses are `ρ0 V` with `ρ0 = fluid.density`.
#[derive(Debug, Clone, Default)]
pub struct FluidParticles<const D: usize> {
    /// Positions [m], inside the domain.
    pub position: Vec<Vector<D>>,
    /// Velocities [m/s].
    pub velocity: Vec<Vector<D>>,
    /// Volumes [m^D], positive (a lattice of spacing Δx: Δx^D).
    pub volume: Vec<f64>,
    /// Pressures [Pa]; empty for zero.
    pub pressure: Vec<f64>,
}

/// The box, kernel and the fluid particles `fluid` made in code (checked: one value per
/// particle in every field, finite, inside the domain, positive volumes; an error names the
/// field and the particle).
pub fn fluid_from_particles<const D: usize>(scene: &Scene, fluid: &FluidParticles<D>) -> Result<Setup<D>, SceneError> {
    let Setup { domain, kernel, .. } = empty_fluid(scene)?;
    let n = fluid.position.len();
    let field = |name: &str, k: usize| format!("particles.{name}[{k}]");
    for (name, len) in [("velocity", fluid.velocity.len()), ("volume", fluid.volume.len())] {
        if len != n {
            return Err(invalid(format!("particles.{name}"), format!("has {len} values for {n} positions")));
        }
    }
    if !fluid.pressure.is_empty() && fluid.pressure.len() != n {
        return Err(invalid("particles.pressure", format!("has {} values for {n} positions", fluid.pressure.len())));
    }
    if n == 0 {
        return Err(invalid("particles.position", "holds no particle"));
    }
    let rho0 = scene.fluid.density;
    let mut particles = Particles::new();
    for k in 0..n {
        let (position, velocity, volume) = (fluid.position[k], fluid.velocity[k], fluid.volume[k]);
        let pressure = fluid.pressure.get(k).copied().unwrap_or(0.0);
        if !position.iter().all(|c| c.is_finite()) || !domain.contains(&position) {
            return Err(invalid(field("position", k), format!("{position:?} is not inside the domain")));
        }
        if !velocity.iter().all(|c| c.is_finite()) {
            return Err(invalid(field("velocity", k), format!("{velocity:?} is not finite")));
        }
        if !(volume.is_finite() && volume > 0.0) {
            return Err(invalid(field("volume", k), format!("must be positive, got {volume}")));
        }
        if !pressure.is_finite() {
            return Err(invalid(field("pressure", k), format!("must be finite, got {pressure}")));
        }
        let init = ParticleInit { position, velocity, mass: rho0 * volume, density: rho0, pressure };
        particles.push(Kind::Fluid, init).map_err(|e| invalid(field("position", k), e.to_string()))?;
    }
    Ok(Setup { domain, kernel, particles })
}

/// The world of `scene` around the fluid of `setup` (walls, ghosts, neighbour list).
pub fn world_from<const D: usize>(scene: &Scene, setup: Setup<D>) -> Result<World<D>, SimulationError> {
    let to_vector = |v: &[f64]| Vector::<D>::from_iterator(v.iter().copied());
    let support = setup.kernel.support();
    let skin = SKIN_FRACTION * support;
    let layer = support + skin;
    let mut walls = Vec::new();
    let mut wall_names = Vec::new();
    let (mut lo, mut hi) = (*setup.domain.min(), *setup.domain.max());
    for (axis, is_max_face, wall, key) in scene.walls.faces() {
        let position = if is_max_face { setup.domain.max()[axis] } else { setup.domain.min()[axis] };
        let velocity = wall.velocity.as_deref().map(to_vector).unwrap_or_else(Vector::<D>::zeros);
        walls.push(PlanarWall { axis, position, is_max_face, condition: wall.condition, velocity });
        wall_names.push(key.to_string());
        if is_max_face {
            hi[axis] += 1.01 * layer;
        } else {
            lo[axis] -= 1.01 * layer;
        }
    }
    let rho0 = scene.fluid.density;
    let body_force = scene.body_force_at_start().as_deref().map(to_vector);
    let bodies = scene
        .bodies
        .iter()
        .enumerate()
        .map(|(k, b)| body::<D>(b, k, scene))
        .collect::<Result<Vec<_>, _>>()
        .map_err(SimulationError::Scene)?;
    wall_names.extend((0..bodies.len()).map(|k| format!("bodies[{k}]")));
    let ghosts = (!walls.is_empty() || !bodies.is_empty()).then(|| {
        let ghosts = GhostWalls::new(walls, scene.walls.no_slip, body_force.map(|f| f * rho0)).with_bodies(bodies);
        let ghosts = match scene.walls.ghosts {
            WallGhosts::Mirror => ghosts,
            WallGhosts::Fixed => {
                ghosts.with_fixed_walls(setup.domain.min(), setup.domain.max(), scene.resolution.dx, layer)
            }
        };
        ghosts.with_fixed_ghosts(setup.kernel, scene.resolution.dx, layer, rho0)
    });
    let search_domain = Domain::new(lo, hi, *setup.domain.periodic())
        .map_err(|e| SimulationError::Setup { key: "domain", message: e.to_string() })?;
    let search = NeighbourSearch::new(&search_domain, support + skin)
        .map_err(|source| SimulationError::Neighbours { step: 0, time: 0.0, source })?;
    let mut world = World {
        domain: setup.domain,
        search_domain,
        kernel: setup.kernel,
        particles: setup.particles,
        ghosts,
        neighbours: NeighbourList::new(),
        search,
        skin,
        position_at_build: Vec::new(),
        wall_names,
        rho0,
        viscosity: scene.physics.viscosity,
        viscous_laplacian: scene.physics.viscous_laplacian,
        body_force,
        free_surface: None,
        rebuilds: 0,
        wall_put_backs: 0,
        ppe_grounded_groups: 0,
    };
    if let Some(free_surface) = &scene.free_surface {
        world.free_surface = Some(Treatment::new(free_surface.detector, &world.kernel, scene.resolution.dx));
    }
    if let Some(ghosts) = &world.ghosts {
        if let Some((particle, wall)) = ghosts.penetration(&world.particles.position) {
            return Err(SimulationError::Setup {
                key: "fluid.blocks",
                message: format!("particle {particle} starts outside wall {}", world.wall_names[wall]),
            });
        }
    }
    world.rebuild(0, 0.0)?;
    if let Some((i, j)) = world.coincident_pair(scene.resolution.dx) {
        let x: Vec<f64> = world.particles.position[i].iter().copied().collect();
        return Err(SimulationError::Setup {
            key: "fluid.blocks",
            message: format!("fluid particles {i} and {j} start at the same position {x:?} (do two blocks overlap?)"),
        });
    }
    Ok(world)
}

/// The scheme a scene's `[scheme]` and `[stabilisation]` declare, with its plan for `world`.
pub fn scheme<const D: usize>(
    scene: &Scene,
    world: &mut World<D>,
    velocity_floor: Option<f64>,
) -> Result<Box<dyn crate::schemes::Scheme<D>>, SimulationError> {
    let mean_pressure = (world.closed() && world.free_surface.is_none()).then(|| world.mean_fluid_pressure());
    let xsph = scene.stabilisation.xsph_eps.map(|eps| (eps, scene.stabilisation.xsph_applies_to));
    let taylor_correction = scene.stabilisation.shift_correction == Some(ShiftCorrection::TaylorSeries);
    let shifting = scene.stabilisation.shifting.map(|coefficient| Shifting {
        coefficient,
        dx: scene.resolution.dx,
        taylor_correction,
    });
    let shared = Shared {
        xsph,
        pressure_pairs: scene.stabilisation.pressure_pairs(),
        shifting,
        mean_pressure,
        background_pressure: scene.stabilisation.background_pressure,
        velocity_floor,
    };
    scene.scheme.build(world, &shared)
}
