//! Boundaries: what bounds the fluid and how it acts on it.
//!
//! - [`ghosts`]: the ghost set of a scene — mirror ghosts of the planar walls on the faces of
//!   the domain (paper, section 6.1) and of bodies, fixed ghosts of walls and boxes (Marrone
//!   et al. 2011), their refresh from the fluid, and the put-back at walls.
//! - [`bodies`]: rigid bodies in the fluid (ball, box): geometry, mirror maps, fixed-ghost
//!   lattices.
//! - [`coupling`]: how each ghost's pressure follows from the fluid's, the description the
//!   PPE assembly and the WCSPH ghost density read.
//! - [`loads`]: the force the fluid exerts on each body.
//! - [`damping`]: the damping zone that restores a uniform stream in a periodic channel.
//!
//! A scheme meets the boundary through the ghosts alone: each ghost is a particle of the
//! neighbour list whose state follows from the fluid's by [`ghosts::GhostWalls`]'s rules, and
//! whose pressure [`ghosts::GhostWalls::coupling`] describes as a combination of fluid
//! pressures ([`Coupling`]), for the linear system of the semi-implicit PPE. A new wall model is a new
//! ghost rule here; the schemes do not change.

pub mod bodies;
pub mod coupling;
pub mod damping;
pub mod ghosts;
pub mod loads;

pub use bodies::{Body, BodySpec, Shape};
pub use coupling::Coupling;
pub use damping::{DampingZone, DampingZoneSpec};
pub use ghosts::{FixedStencils, GhostWalls, NoSlipTreatment, PlanarWall, WallCondition};
pub use loads::{Load, LoadInput};
