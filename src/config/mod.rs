//! The configuration: scene files, a TOML description of one simulation — dimension, domain, resolution,
//! kernel, the fluid it starts with and the physics (effects) it calls for.
//!
//! Parsing is strict (`deny_unknown_fields`, tagged enums) and every value is validated
//! before anything runs; an error names the key (`resolution.dx`, `fluid.blocks[1].max[0]`)
//! and says what is allowed. An effect the scene does not declare is absent: it is not a
//! coefficient set to zero, and the solver builds no stage for it.
//!
//! ```toml
//! name = "periodic box"
//! dimension = 2
//! kernel = "cubic_spline"
//!
//! [domain]
//! min = [0.0, 0.0]
//! max = [1.0, 1.0]
//! periodic = [true, true]
//!
//! [resolution]
//! dx = 0.02
//! h_over_dx = 1.3
//!
//! [fluid]
//! density = 1000.0
//! blocks = [{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }]
//!
//! [physics]
//! viscosity = 0.01          # kinematic [m²/s]; omit for an inviscid scene
//! body_force = [0.0, -9.81] # [m/s²]; omit for none
//! ```

//!
//! Each physics module owns the serde type of its own section (a body, a wall condition, a
//! solver); this module gathers them into a [`Scene`] and validates the whole
//! ([`validate`]). [`crate::setup`] turns a validated scene into a [`crate::world::World`].
//! No physics module imports this one.

mod validate;

pub use validate::FluidSource;

use crate::boundary::bodies::BodySpec;
use crate::boundary::damping::DampingZoneSpec;
pub use crate::boundary::ghosts::{NoSlipTreatment, WallCondition};
pub use crate::free_surface::FreeSurfaceDetector;
use crate::geometry::stl::MeshError;
use crate::kernel::KernelKind;
use crate::operators::PressurePairs;
pub use crate::operators::{LaplacianForm, PressureGradientForm};
pub use crate::ppe::{PpeSolver, PpeVariant};
pub use crate::schemes::explicit_isph::ExplicitIsphConfig;
pub use crate::schemes::riemann_sph::{RiemannLimiter, RiemannReconstruction, RiemannSphConfig};
pub use crate::schemes::semi_implicit_isph::SemiImplicitIsphConfig;
pub use crate::schemes::wcsph::WcsphConfig;
pub use crate::schemes::weakly_compressible::WcsphIntegrator;
pub use crate::schemes::SchemeSpec;
pub use crate::stabilisation::XsphTarget;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub(crate) use crate::error::invalid;
pub use crate::error::SceneError;

/// A whole scene, as read from TOML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// A human-readable name.
    #[serde(default)]
    pub name: Option<String>,
    /// 2 or 3.
    pub dimension: usize,
    /// The smoothing kernel (default: the paper's cubic spline).
    #[serde(default = "default_kernel")]
    pub kernel: KernelKind,
    pub domain: DomainSpec,
    pub resolution: Resolution,
    pub fluid: FluidSpec,
    /// The effects the scene calls for; absent ones are not simulated.
    #[serde(default)]
    pub physics: Physics,
    /// Walls on the faces of the domain; a face that is neither periodic nor a wall is open.
    #[serde(default)]
    pub walls: Walls,
    /// Stabilisation terms (XSPH, background pressure); each absent unless declared.
    #[serde(default)]
    pub stabilisation: Stabilisation,
    /// The free surface and its treatment; absent for a closed (walled or periodic) domain.
    /// An ISPH scene with an open face must declare it.
    #[serde(default)]
    pub free_surface: Option<FreeSurface>,
    /// The time-stepping scheme and its parameters.
    #[serde(default)]
    pub scheme: SchemeSpec,
    /// Time-step control and end time.
    #[serde(default)]
    pub time: Time,
    /// Snapshots, probes and checkpoints.
    #[serde(default)]
    pub output: Output,
    /// The health guards that stop a failing run (always on; their bounds can be set).
    #[serde(default)]
    pub guards: Guards,
    /// Fixed bodies in the fluid (a cylinder); the fluid blocks are cut around them.
    #[serde(default)]
    pub bodies: Vec<BodySpec>,
    /// A zone restoring a uniform stream along a periodic axis (flow past a body); absent for none.
    #[serde(default)]
    pub damping_zone: Option<DampingZoneSpec>,
}

fn default_kernel() -> KernelKind {
    KernelKind::CubicSpline
}

/// The computational box [m].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
    /// One flag per axis (default: none periodic).
    #[serde(default)]
    pub periodic: Option<Vec<bool>>,
}

/// Particle spacing and smoothing length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Resolution {
    /// Initial particle spacing Δx [m].
    pub dx: f64,
    /// Smoothing length over spacing, `h/Δx` (default 1.3).
    #[serde(default = "default_h_over_dx")]
    pub h_over_dx: f64,
}

fn default_h_over_dx() -> f64 {
    1.3
}

/// The fluid: rest density and the regions it fills at t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Rest density ρ0 [kg/m³].
    pub density: f64,
    pub blocks: Vec<Block>,
    /// The velocity at t = 0 (default: at rest).
    #[serde(default)]
    pub initial_velocity: InitialVelocity,
    /// The pressure at t = 0 (default: zero).
    #[serde(default)]
    pub initial_pressure: InitialPressure,
}

/// The velocity field at t = 0.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialVelocity {
    /// At rest.
    #[default]
    Rest,
    /// A uniform velocity [m/s].
    Uniform { velocity: Vec<f64> },
    /// The 2D Taylor–Green vortex `u = −U cos(2πx/L) sin(2πy/L)`, `v = U sin(2πx/L) cos(2πy/L)`,
    /// with `L` the domain's x length and `U` the amplitude [m/s].
    TaylorGreen { amplitude: f64 },
    /// One expression of `x`, `y` (and `z` in 3D) per component [m/s], e.g.
    /// `u = ["-100 * x", "100 * y"]`.
    Expression { u: Vec<String> },
}

/// The pressure field at t = 0.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialPressure {
    /// p = 0.
    #[default]
    Zero,
    /// `p = ρ0 F · (x − x_ref)` (the hydrostatic field of the body force), zero at `reference`.
    Hydrostatic { reference: Vec<f64> },
    /// The Taylor–Green pressure `p = −ρ0 U²/4 [cos(4πx/L) + cos(4πy/L)]`
    /// (needs the Taylor–Green initial velocity).
    TaylorGreen,
    /// An expression of `x`, `y` (and `z` in 3D) [Pa], e.g. `p = "1000 * (1 - x^2 - y^2)"`.
    Expression { p: String },
}

/// One wall on a face of the domain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    pub condition: WallCondition,
    /// Tangential velocity of a moving wall (the cavity lid) [m/s]; absent for a fixed wall.
    #[serde(default)]
    pub velocity: Option<Vec<f64>>,
}

/// Walls on the faces of the domain box, by face.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Walls {
    #[serde(default)]
    pub x_min: Option<Wall>,
    #[serde(default)]
    pub x_max: Option<Wall>,
    #[serde(default)]
    pub y_min: Option<Wall>,
    #[serde(default)]
    pub y_max: Option<Wall>,
    #[serde(default)]
    pub z_min: Option<Wall>,
    #[serde(default)]
    pub z_max: Option<Wall>,
    /// How no-slip walls enter the scheme (default: De Leffe's split).
    #[serde(default)]
    pub no_slip: NoSlipTreatment,
    /// How the walls are discretised (default: mirror ghosts).
    #[serde(default)]
    pub ghosts: WallGhosts,
}

/// The ghost particles that stand for the walls on the faces of the domain.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallGhosts {
    /// Each fluid particle within the layer mirrored across the wall (paper, section 6.1). A
    /// particle's repulsion by its own image vanishes as it reaches the wall.
    #[default]
    Mirror,
    /// Marrone et al.'s (2011) fixed ghosts: a lattice of particles at fixed places outside the
    /// wall, each taking the fluid's state interpolated at its mirror image (velocity mirrored,
    /// pressure continued hydrostatically). The wall holds a particle that touches it.
    Fixed,
}

/// The `walls.` key of each face, axis by axis, min face first.
const FACE_KEYS: [&str; 6] = ["walls.x_min", "walls.x_max", "walls.y_min", "walls.y_max", "walls.z_min", "walls.z_max"];

impl Walls {
    /// The walls as `(axis, is_max_face, wall, key)`.
    pub fn faces(&self) -> Vec<(usize, bool, &Wall, &'static str)> {
        let walls = [&self.x_min, &self.x_max, &self.y_min, &self.y_max, &self.z_min, &self.z_max];
        walls
            .into_iter()
            .zip(FACE_KEYS)
            .enumerate()
            .filter_map(|(f, (wall, key))| wall.as_ref().map(|w| (f / 2, f % 2 == 1, w, key)))
            .collect()
    }
}

/// Optional stabilisation terms.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stabilisation {
    /// XSPH ε (eq 23); absent for no XSPH.
    #[serde(default)]
    pub xsph_eps: Option<f64>,
    /// What the XSPH correction is added to (default: the velocity, as the paper describes it).
    #[serde(default)]
    pub xsph_applies_to: XsphTarget,
    /// Background pressure added in the pressure gradient (eq 12) [Pa]; absent for none.
    #[serde(default)]
    pub background_pressure: Option<f64>,
    /// Particle shifting (Lind et al. 2012): `δr_i = −A h |u_i| Δt ∇C_i` with the coefficient
    /// `A` given here (Lind uses 1–6, typically 2); absent for no shifting. Not in the paper:
    /// plain ISPH_DF loses its particle order on the Taylor–Green vortex without it.
    #[serde(default)]
    pub shifting: Option<f64>,
    /// How a shifted particle's state follows it (needs `shifting`; ISPH schemes only);
    /// absent: it keeps its velocity and pressure, as δ⁺-SPH does (Sun et al. 2017).
    #[serde(default)]
    pub shift_correction: Option<ShiftCorrection>,
    /// The pair form of the pressure gradient in the correction (eq 12; ISPH schemes only);
    /// default the paper's symmetric form of eq 8.
    #[serde(default)]
    pub pressure_gradient: PressureGradientForm,
}

impl Stabilisation {
    /// The correction's pair pressure term: the declared form and background pressure.
    pub fn pressure_pairs(&self) -> PressurePairs {
        PressurePairs { form: self.pressure_gradient, background: self.background_pressure.unwrap_or(0.0) }
    }
}

/// The correction of a shifted particle's state (`stabilisation.shift_correction`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShiftCorrection {
    /// Lind et al.'s (2012) first-order Taylor values of the velocity and the pressure at
    /// the particle's new place, bounded by their range over its support; one more pass over
    /// the neighbour list. Without it a shift moves a particle's momentum across the velocity
    /// gradient unchanged. At D/Δx = 20, A = 6, it moves the cylinder's Cd from 2.44 to 2.38
    /// (Re 20) and from 1.59 to 1.76 (Re 40).
    TaylorSeries,
}

/// The free surface of a scene with open faces (paper, section 6 and 6.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FreeSurface {
    /// How surface particles are found; the dynamic condition `p = 0` is imposed on them in
    /// the PPE.
    pub detector: FreeSurfaceDetector,
}

/// Time-step control (eq 24–25 and a body-force limit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// Simulated end time [s].
    #[serde(default = "default_end")]
    pub end: f64,
    /// Convective CFL number of eq 24, `Δt ≤ CFL h / u_max`.
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// Viscous number of eq 25, `Δt ≤ CFL_ν h² / ν`.
    #[serde(default = "default_cfl_viscous")]
    pub cfl_viscous: f64,
    /// Body-force number, `Δt ≤ CFL_F √(h / |F|)`.
    #[serde(default = "default_cfl_force")]
    pub cfl_force: f64,
    /// A fixed time step [s], overriding the limits above (to compare schemes at equal Δt).
    #[serde(default)]
    pub dt: Option<f64>,
    /// The smallest `u_max` used in eq 24 [m/s] (flows that start at rest); default: the
    /// largest of the initial speed, the wall speeds, the damping zone's stream speed and
    /// `√(|F| L)` with `L` the longest edge.
    #[serde(default)]
    pub velocity_floor: Option<f64>,
}

fn default_true() -> bool {
    true
}

fn is_true(value: &bool) -> bool {
    *value
}

fn default_end() -> f64 {
    1.0
}
fn default_cfl() -> f64 {
    0.1
}
fn default_cfl_viscous() -> f64 {
    0.125
}
fn default_cfl_force() -> f64 {
    0.25
}

impl Default for Time {
    fn default() -> Self {
        Time {
            end: default_end(),
            cfl: default_cfl(),
            cfl_viscous: default_cfl_viscous(),
            cfl_force: default_cfl_force(),
            dt: None,
            velocity_floor: None,
        }
    }
}

/// Snapshots and probes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Interval between VTK snapshots [s]; absent for none.
    #[serde(default)]
    pub snapshot_interval: Option<f64>,
    /// Whether snapshots hold the ghost particles (default true; written out only when false,
    /// so a resolved scene without the key reads as before).
    #[serde(default = "default_true", skip_serializing_if = "is_true")]
    pub snapshot_ghosts: bool,
    /// Whether snapshots are zlib-compressed (default false; VTK, ParaView and meshio read both).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub snapshot_compress: bool,
    /// Interval between probe samples [s] (default: every 1/100 of the run).
    #[serde(default)]
    pub probe_interval: Option<f64>,
    #[serde(default)]
    pub probes: Vec<Probe>,
    /// Interval between restart checkpoints [s]; absent for none.
    #[serde(default)]
    pub checkpoint_interval: Option<f64>,
}

impl Default for Output {
    fn default() -> Self {
        Self {
            snapshot_interval: None,
            snapshot_ghosts: true,
            snapshot_compress: false,
            probe_interval: None,
            probes: Vec::new(),
            checkpoint_interval: None,
        }
    }
}

/// The bounds of the health check run after every step (see
/// [`crate::world::World::check_health`]). Non-finite values, a density that is not
/// positive, particles out of the domain or through a wall always stop a run; these two
/// bounds say when a run that is still finite has failed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Guards {
    /// The run stops when the fluid's kinetic energy exceeds this multiple of `½ M u_ref²`,
    /// with `M` the fluid mass and `u_ref` the reference speed of the time step (the
    /// `time.velocity_floor`, or its default); no bound when the scene has no reference
    /// speed. The default 100 allows speeds about ten times `u_ref` everywhere.
    #[serde(default = "default_kinetic_energy_factor")]
    pub kinetic_energy_factor: f64,
    /// The run stops when a fluid particle moves faster than this multiple of `u_ref` (a
    /// local blow-up — a few particles shot out of a clump — long before it shows in the
    /// total energy); no bound when the scene has no reference speed.
    #[serde(default = "default_speed_factor")]
    pub speed_factor: f64,
    /// The run stops when the time step falls below this fraction of the first step's
    /// (the last step, cut to end at `time.end`, is exempt).
    #[serde(default = "default_dt_floor_fraction")]
    pub dt_floor_fraction: f64,
}

fn default_kinetic_energy_factor() -> f64 {
    100.0
}
fn default_speed_factor() -> f64 {
    10.0
}
fn default_dt_floor_fraction() -> f64 {
    1e-3
}

impl Default for Guards {
    fn default() -> Self {
        Guards {
            kinetic_energy_factor: default_kinetic_energy_factor(),
            speed_factor: default_speed_factor(),
            dt_floor_fraction: default_dt_floor_fraction(),
        }
    }
}

/// A point probe or a line profile, sampled by SPH interpolation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Probe {
    Point { name: String, position: Vec<f64> },
    Line { name: String, from: Vec<f64>, to: Vec<f64>, points: usize },
}

impl Probe {
    pub fn name(&self) -> &str {
        match self {
            Probe::Point { name, .. } | Probe::Line { name, .. } => name,
        }
    }
}

/// A region filled with particles: the points of a cell-centred lattice of spacing Δx over the
/// box that bounds it, from that box's lower corner, that lie inside it
/// ([`crate::geometry::Solid`]). Lengths in m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum Block {
    /// An axis-aligned box `[min, max)`.
    Box { min: Vec<f64>, max: Vec<f64> },
    /// A disc (2D).
    Disc { centre: Vec<f64>, radius: f64 },
    /// A sphere (3D).
    Sphere { centre: Vec<f64>, radius: f64 },
    /// A circular cylinder with flat ends, its axis from `from` to `to` (3D).
    Cylinder { from: Vec<f64>, to: Vec<f64>, radius: f64 },
    /// A simple polygon (2D): at least three `[x, y]` vertices in order, closed implicitly.
    Polygon { vertices: Vec<Vec<f64>> },
    /// `of` without the blocks `minus` (fluid with a hole); its lattice is `of`'s.
    Difference { of: std::boxed::Box<Block>, minus: Vec<Block> },
    /// The solid a closed triangle mesh bounds (3D): an STL file, binary or ASCII, its path
    /// relative to the scene file's directory, each vertex `v` placed at `scale v + offset`
    /// [m] (default 1 and none).
    Stl {
        file: std::path::PathBuf,
        #[serde(default = "crate::geometry::stl::unit_scale")]
        scale: f64,
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        offset: Vec<f64>,
    },
}

impl Block {
    /// The box `(min, max)` that bounds the block in a scene of `dimension` 2 or 3 [m].
    pub fn bounds(&self, dimension: usize) -> Result<(Vec<f64>, Vec<f64>), MeshError> {
        fn plain<const D: usize>(
            (lo, hi): (crate::domain::Vector<D>, crate::domain::Vector<D>),
        ) -> (Vec<f64>, Vec<f64>) {
            (lo.iter().copied().collect(), hi.iter().copied().collect())
        }
        Ok(match dimension {
            2 => plain(self.solid::<2>()?.bounds()),
            _ => plain(self.solid::<3>()?.bounds()),
        })
    }

    /// The solid this block fills, in `D` dimensions (the block is assumed validated); an STL
    /// block's file is read and checked each time.
    pub fn solid<const D: usize>(&self) -> Result<crate::geometry::Solid<D>, MeshError> {
        use crate::geometry::Solid;
        let v = |c: &[f64]| crate::domain::Vector::<D>::from_fn(|a, _| c[a]);
        Ok(match self {
            Block::Box { min, max } => Solid::Box { min: v(min), max: v(max) },
            Block::Disc { centre, radius } | Block::Sphere { centre, radius } => {
                Solid::Ball { centre: v(centre), radius: *radius }
            }
            Block::Cylinder { from, to, radius } => Solid::Cylinder { from: v(from), to: v(to), radius: *radius },
            Block::Polygon { vertices } => Solid::Polygon { vertices: vertices.iter().map(|p| v(p)).collect() },
            Block::Difference { of, minus } => Solid::Difference {
                of: std::boxed::Box::new(of.solid()?),
                minus: minus.iter().map(Block::solid).collect::<Result<_, _>>()?,
            },
            Block::Stl { file, scale, offset } => {
                Solid::Surface(std::sync::Arc::new(crate::geometry::stl::read(file, *scale, offset)?))
            }
        })
    }

    /// Makes a relative STL path relative to `directory` instead (the scene file's).
    fn resolve_paths(&mut self, directory: &Path) {
        match self {
            Block::Stl { file, .. } if file.is_relative() => *file = directory.join(&*file),
            Block::Difference { of, minus } => {
                of.resolve_paths(directory);
                minus.iter_mut().for_each(|m| m.resolve_paths(directory));
            }
            _ => {}
        }
    }
}

/// The effects a scene declares.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Kinematic viscosity ν [m²/s]; absent for an inviscid fluid.
    #[serde(default)]
    pub viscosity: Option<f64>,
    /// A uniform body force per unit mass F [m/s²]; absent for none.
    #[serde(default)]
    pub body_force: Option<Vec<f64>>,
    /// A uniform body force per unit mass that changes in time, one expression of `t` [s] per
    /// component [m/s²], e.g. `["0.5 * sin(4.4 * t)", "-9.81"]` for a tank shaken sideways, in
    /// its own frame; evaluated at the start of each step. In place of `body_force`.
    #[serde(default)]
    pub body_force_of_t: Option<Vec<String>>,
    /// The Laplacian of the viscous term `ν ∇²u` (eq 7) in the ISPH schemes: `"morris"` (eq 9,
    /// the default) or `"consistent"` (Fatehi & Manzari's, exact for quadratic fields; two
    /// passes over the neighbours in place of one).
    #[serde(default)]
    pub viscous_laplacian: LaplacianForm,
}

impl Scene {
    /// Parses and validates a scene from TOML text.
    pub fn from_toml(text: &str) -> Result<Self, SceneError> {
        Self::parse(text, None)
    }

    /// Reads, parses and validates a scene file.
    /// The scene in the file at `path`, its STL paths taken relative to the file's directory.
    pub fn from_file(path: &Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| SceneError::Io { path: path.display().to_string(), source })?;
        Self::parse(&text, Some(path))
    }

    fn parse(text: &str, path: Option<&Path>) -> Result<Self, SceneError> {
        let mut scene: Scene = toml::from_str(text)
            .map_err(|e| SceneError::Parse { path: path.map(|p| p.display().to_string()), message: e.to_string() })?;
        if let Some(directory) = path.and_then(Path::parent) {
            scene.fluid.blocks.iter_mut().for_each(|b| b.resolve_paths(directory));
            for body in &mut scene.bodies {
                if let BodySpec::Stl { file, .. } = body {
                    if file.is_relative() {
                        *file = directory.join(&*file);
                    }
                }
            }
        }
        scene.validate()?;
        Ok(scene)
    }

    /// The body force per unit mass at t = 0 [m/s²]: `physics.body_force`, or
    /// `physics.body_force_of_t` evaluated at 0 (none if it does not evaluate; validation
    /// reports that).
    pub fn body_force_at_start(&self) -> Option<Vec<f64>> {
        match (&self.physics.body_force, &self.physics.body_force_of_t) {
            (Some(force), _) => Some(force.clone()),
            (None, Some(components)) => {
                let parsed = crate::expression::Expression::parse_each(components, &["t"]).ok()?;
                parsed.iter().map(|e| e.eval(&[0.0])).collect::<Result<Vec<f64>, _>>().ok()
            }
            (None, None) => None,
        }
    }

    /// The variables of a field written as an expression of position: `x`, `y` (and `z`).
    pub fn position_variables(&self) -> &'static [&'static str] {
        if self.dimension == 2 {
            &["x", "y"]
        } else {
            &["x", "y", "z"]
        }
    }

    /// Checks that `values` has one finite component per dimension.
    pub(crate) fn check_vector(&self, key: &str, values: &[f64]) -> Result<(), SceneError> {
        let dim = self.dimension;
        if values.len() != dim {
            return Err(invalid(key, format!("needs {dim} components (dimension = {dim}), got {}", values.len())));
        }
        if let Some(a) = values.iter().position(|v| !v.is_finite()) {
            return Err(invalid(format!("{key}[{a}]"), format!("must be finite, got {}", values[a])));
        }
        Ok(())
    }

    /// The periodic flags, one per axis.
    pub fn periodic(&self) -> Vec<bool> {
        self.domain.periodic.clone().unwrap_or_else(|| vec![false; self.dimension])
    }

    /// Smoothing length h [m].
    pub fn h(&self) -> f64 {
        self.resolution.h_over_dx * self.resolution.dx
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
        dimension = 2
        [domain]
        min = [0.0, 0.0]
        max = [1.0, 1.0]
        periodic = [true, true]
        [resolution]
        dx = 0.05
        [fluid]
        density = 1000.0
        blocks = [{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }]
    "#;

    fn error_of(text: &str) -> String {
        Scene::from_toml(text).unwrap_err().to_string()
    }

    #[test]
    fn good_scene_builds_its_particles() {
        let scene = Scene::from_toml(GOOD).unwrap();
        assert_eq!(scene.kernel, KernelKind::CubicSpline);
        assert_eq!(scene.resolution.h_over_dx, 1.3);
        assert!(scene.physics.viscosity.is_none());
        let setup = crate::setup::fluid::<2>(&scene).unwrap();
        assert_eq!(setup.particles.count(crate::particles::Kind::Fluid), 400);
        assert!((setup.particles.mass[0] - 1000.0 * 0.05 * 0.05).abs() < 1e-12);
        assert!(crate::setup::fluid::<3>(&scene).is_err());
    }

    #[test]
    fn unknown_key_is_named() {
        let e = error_of(&GOOD.replace("dx = 0.05", "dx = 0.05\nspacing = 2"));
        assert!(e.contains("unknown field `spacing`"), "{e}");
    }

    #[test]
    fn impossible_values_name_their_key() {
        let cases = [
            (GOOD.replace("dx = 0.05", "dx = -0.05"), "resolution.dx"),
            (GOOD.replace("dx = 0.05", "dx = 0.05\nh_over_dx = 0.5"), "resolution.h_over_dx"),
            (GOOD.replace("max = [1.0, 1.0]\n", "max = [1.0, 1.0, 1.0]\n"), "domain.max"),
            (GOOD.replace("max = [1.0, 1.0] }", "max = [1.0, 1.5] }"), "fluid.blocks[0].max[1]"),
            (GOOD.replace("density = 1000.0", "density = 0.0"), "fluid.density"),
            (GOOD.replace("dimension = 2", "dimension = 4"), "dimension"),
            (GOOD.replace("dx = 0.05", "dx = 0.2"), "domain.periodic[0]"),
            (format!("{GOOD}\n[physics]\nviscosity = 0.0"), "physics.viscosity"),
            (format!("{GOOD}\n[physics]\nbody_force = [0.0]"), "physics.body_force"),
        ];
        for (text, key) in cases {
            let e = error_of(&text);
            assert!(e.contains(&format!("`{key}`")), "expected key {key} in: {e}");
        }
    }

    #[test]
    fn a_free_surface_is_declared_exactly_when_there_is_one() {
        let walled = GOOD.replace("periodic = [true, true]", "").replace("max = [1.0, 1.0] }", "max = [1.0, 0.5] }")
            + "\n[physics]\nbody_force = [0.0, -9.81]\n[walls]\nx_min = { condition = \"free_slip\" }\n\
               x_max = { condition = \"free_slip\" }\ny_min = { condition = \"free_slip\" }\n";
        // Half-filled tank with an open top, then with a roof: both have a free surface.
        let e = error_of(&walled);
        assert!(e.contains("`free_surface`") && e.contains("y_max"), "{e}");
        let roofed = walled.clone() + "y_max = { condition = \"free_slip\" }\n";
        let e = error_of(&roofed);
        assert!(e.contains("`free_surface`") && e.contains("leave part of the domain empty"), "{e}");
        let declared = "\n[free_surface]\ndetector = { kind = \"marrone\" }\n";
        assert!(Scene::from_toml(&(roofed.clone() + declared)).unwrap().has_free_surface());
        // A full closed box has none.
        let full = roofed.replace("max = [1.0, 0.5] }", "max = [1.0, 1.0] }");
        let e = error_of(&(full + declared));
        assert!(e.contains("`free_surface`") && e.contains("no free surface"), "{e}");
        // Impossible thresholds and combinations name their key.
        let cases = [
            ("{ kind = \"density\", threshold = 1.2 }", "free_surface.detector.threshold"),
            ("{ kind = \"position_divergence\", threshold = 2.5 }", "free_surface.detector.threshold"),
            ("{ kind = \"marrone\", isolated_below = 0.8 }", "free_surface.detector.interior_above"),
            ("{ kind = \"marrone\", compressed_above = 0.0 }", "free_surface.detector.compressed_above"),
        ];
        for (detector, key) in cases {
            let e = error_of(&format!("{roofed}\n[free_surface]\ndetector = {detector}\n"));
            assert!(e.contains(&format!("`{key}`")), "{detector}: {e}");
        }
        let wcsph = format!("{roofed}{declared}\n[scheme]\nkind = \"wcsph\"\n");
        assert!(error_of(&wcsph).contains("wcsph treats the free surface intrinsically"));
        let semi = format!("{roofed}\n[free_surface]\ndetector = {{ kind = \"intrinsic\" }}\n[scheme]\nkind = \"semi_implicit_isph\"\n");
        assert!(error_of(&semi).contains("`free_surface.detector`"));
        // WCSPH shifts only where there is no free surface to shift across.
        let shifted = "\n[stabilisation]\nshifting = 2.0\n[scheme]\nkind = \"wcsph\"\n";
        let e = error_of(&(roofed.clone() + shifted));
        assert!(e.contains("`stabilisation.shifting`") && e.contains("across the free surface"), "{e}");
        let full = roofed.replace("max = [1.0, 0.5] }", "max = [1.0, 1.0] }");
        assert!(Scene::from_toml(&(full + shifted)).is_ok());
    }

    #[test]
    fn malformed_toml_and_unknown_enum_are_errors() {
        assert!(error_of("dimension = ").contains("malformed scene"));
        let e = error_of(&format!("kernel = \"spline9\"\n{GOOD}"));
        assert!(e.contains("unknown variant `spline9`"), "{e}");
        let e = error_of(&GOOD.replace("shape = \"box\"", "shape = \"cone\""));
        assert!(e.contains("cone"), "{e}");
        // A scheme's own section is strict too, and its kind must be registered.
        let e = error_of(&format!("{GOOD}\n[scheme]\nkind = \"wcsph\"\nsound_sped = 10.0\n"));
        assert!(e.contains("unknown field `sound_sped`"), "{e}");
        let e = error_of(&format!("{GOOD}\n[scheme]\nkind = \"hllc_sph\"\n"));
        assert!(e.contains("unknown variant `hllc_sph`"), "{e}");
        let explicit = Scene::from_toml(&format!("{GOOD}\n[scheme]\nkind = \"explicit_isph\"\n")).unwrap();
        assert_eq!(explicit.scheme, SchemeSpec::default());
    }
}
