//! Ghost particles for planar walls on the faces of the domain box (paper, section 6.1).
//!
//! A fluid particle closer than the ghost layer (kernel support plus the neighbour-list
//! skin) to one or more walls is mirrored across each of them, and across every
//! combination of them: at a corner of two walls a particle has three images (two single
//! mirrors and the double mirror), at a corner of three walls in 3D seven. Ghost positions,
//! velocities and pressures are refreshed from their source particle whenever the source
//! moves, so the set of ghosts (and the neighbour list that refers to them) changes only
//! when the neighbour list is rebuilt.
//!
//! Velocities: across a free-slip wall the normal component is reversed and the tangential
//! ones kept (symmetric); across a no-slip wall `u_g = 2 u_w − u` (antisymmetric about the
//! wall velocity `u_w`). Mirrors compose: a corner image applies each wall's rule in turn.
//! With De Leffe's split ([`NoSlipTreatment::ViscousOnly`], the default) no-slip walls use
//! the antisymmetric rule in the viscous term only and the symmetric rule for the PPE and the
//! pressure gradient. Pressures are mirrored with the hydrostatic correction of the body
//! force, `p_g = p_s + ρ0 F · (x_g − x_s)`, so that `∂p/∂n = ρ0 F · n` at a wall at rest.
//!
//! Bodies inside the fluid ([`crate::boundary::bodies`], a cylinder) have ghosts in the same set: a
//! fluid particle within the layer of a body is mirrored across its curved surface, with the
//! same velocity rules about the local normal and the same pressure mirror, and the ghost's
//! volume scaled by the mirror's Jacobian. A body ghost is not combined with wall mirrors: a
//! body must lie farther than the layer from every wall.
//!
//! With `walls.ghosts = "fixed"` the planar walls have fixed ghosts too (Marrone et al. 2011,
//! [`GhostWalls::with_fixed_walls`]): the fluid's lattice continued past each wall to the
//! layer's depth (past both walls at a corner), each ghost's state interpolated at its mirror
//! image across the walls it lies past. A fluid particle that reaches a mirror wall meets its
//! own image at distance zero, where the pair force vanishes, so nothing holds it off the wall
//! but the put-back ([`GhostWalls::put_back`]): on the 2D dam break (δ-SPH, Δx = 0.02) the
//! run-up climbed the wall as particles lying on it, put back 10,357 times, against 1,715 with
//! fixed ghosts. Fixed wall ghosts hold walls at rest only.
//!
//! A box ([`crate::boundary::bodies::Shape::Cuboid`]) has fixed ghosts instead, after the mirror ghosts
//! in the ghost range: particles at fixed places inside it whose velocity and pressure are
//! interpolated from the fluid at their mirror images and mirrored by the same rules (see
//! [`crate::boundary::bodies`]). Their stencils, the fluid particles near each image, are gathered
//! whenever the neighbour list is built ([`GhostWalls::gather_stencils`]) and weighted
//! whenever the ghost positions are refreshed.

use super::coupling::Coupling;
use crate::boundary::bodies::{mirror_velocity, reflect, Body, FixedGhost, Reflection};
use crate::domain::Vector;
use crate::kernel::Kernel;
use crate::neighbours::NeighbourSearch;
use crate::particles::{Kind, ParticleError, ParticleInit, Particles};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One planar wall: the face `x[axis] = position` of the domain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarWall<const D: usize> {
    pub axis: usize,
    /// Coordinate of the face [m].
    pub position: f64,
    /// Whether the fluid lies on the side of smaller coordinates (the wall is a max face).
    pub is_max_face: bool,
    pub condition: WallCondition,
    /// Tangential velocity of the wall [m/s] (zero for a fixed wall).
    pub velocity: Vector<D>,
}

impl<const D: usize> PlanarWall<D> {
    /// Distance of `x` from the face, positive on the fluid side [m].
    #[inline(always)]
    pub fn distance(&self, x: &Vector<D>) -> f64 {
        if self.is_max_face {
            self.position - x[self.axis]
        } else {
            x[self.axis] - self.position
        }
    }

    #[inline(always)]
    fn mirror_position(&self, x: &mut Vector<D>) {
        x[self.axis] = 2.0 * self.position - x[self.axis];
    }

    #[inline(always)]
    fn mirror_velocity(&self, u: &mut Vector<D>, condition: WallCondition) {
        match condition {
            WallCondition::FreeSlip => u[self.axis] = 2.0 * self.velocity[self.axis] - u[self.axis],
            WallCondition::NoSlip => *u = 2.0 * self.velocity - *u,
        }
    }
}

/// What a ghost is the image of its source across.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mirror {
    /// Bit `w` set: mirrored across planar wall `w`.
    Walls(u8),
    /// Mirrored across the surface of body `b`.
    Body(u8),
}

/// What a fixed ghost stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FixedOwner {
    /// The walls of the domain it lies past (bit `w` set: past planar wall `w`).
    Walls(u8),
    /// Box `b` (a ghost inside it, or continued past a wall it stands on).
    Body(u8),
}

/// The ghost set of a group of planar walls and bodies.
#[derive(Debug, Clone)]
pub struct GhostWalls<const D: usize> {
    walls: Vec<PlanarWall<D>>,
    bodies: Vec<Body<D>>,
    no_slip: NoSlipTreatment,
    /// Body force per unit mass times ρ0, for the hydrostatic pressure mirror [Pa/m].
    pressure_gradient: Option<Vector<D>>,
    /// Source fluid particle of each ghost.
    sources: Vec<u32>,
    /// What each ghost is mirrored across.
    mirrors: Vec<Mirror>,
    /// Ghost volume over source volume (1 for planar walls, the mirror's Jacobian for bodies),
    /// at the positions the ghosts were selected at.
    jacobians: Vec<f64>,
    /// The surface normal at each body ghost's source, from the last
    /// [`GhostWalls::update_positions`] (unused for wall ghosts).
    normals: Vec<Vector<D>>,
    /// Ghost velocities for the viscous term (no-slip walls antisymmetric).
    viscous_velocity: Vec<Vector<D>>,
    /// The fixed ghosts (after the mirror ghosts in the ghost range): the walls' when they
    /// have fixed ghosts, then the boxes'; and what each stands for.
    fixed: Vec<FixedGhost<D>>,
    fixed_owner: Vec<FixedOwner>,
    /// Whether the planar walls have fixed ghosts instead of mirror ghosts.
    fixed_walls: bool,
    /// Density of the fluid, the fixed ghosts' [kg/m³].
    fixed_density: f64,
    /// The kernel of the fixed ghosts' interpolation weights.
    kernel: Option<Kernel<D>>,
    /// Fixed ghost `k`'s stencil is `stencil[stencil_offsets[k]..stencil_offsets[k + 1]]`: the
    /// fluid particles within the search radius of its image when the list was built, with
    /// their Shepard weights at the last [`GhostWalls::update_positions`].
    stencil_offsets: Vec<usize>,
    stencil: Vec<u32>,
    weights: Vec<f64>,
    /// The fixed ghost each stencil member belongs to, so the weights are computed in one
    /// parallel pass over the members.
    stencil_owner: Vec<u32>,
    /// `1 / Σ_m W(x_image − x_m)` of each fixed ghost's stencil (0 for an empty one).
    inverse_totals: Vec<f64>,
}

/// The fixed ghosts' interpolation, for a linear system that takes their pressures as
/// unknowns' combinations: fixed ghost `k` has
/// `p_k = Σ_m w_m (p_{j_m} + ρ0 F · (x_k − x_{j_m}))` over its stencil `j_m` (fluid indices)
/// with Shepard weights `w_m` (see [`GhostWalls::update_pressures`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct FixedStencils<'a> {
    /// Fixed ghost `k`'s stencil is `members[offsets[k]..offsets[k + 1]]` (`offsets` is empty
    /// or has one entry more than there are fixed ghosts).
    pub offsets: &'a [usize],
    pub members: &'a [u32],
    /// The Shepard weight of each member (all zero for an image with no fluid near it).
    pub weights: &'a [f64],
}

impl FixedStencils<'_> {
    /// The number of fixed ghosts.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Fixed ghost `k`'s stencil members and their weights.
    pub fn of(&self, k: usize) -> (&[u32], &[f64]) {
        let range = self.offsets[k]..self.offsets[k + 1];
        (&self.members[range.clone()], &self.weights[range])
    }
}

impl<const D: usize> GhostWalls<D> {
    /// Ghost walls with the given treatment; `hydrostatic` is `ρ0 F` when a body force acts.
    pub fn new(walls: Vec<PlanarWall<D>>, no_slip: NoSlipTreatment, hydrostatic: Option<Vector<D>>) -> Self {
        assert!(walls.len() <= 8, "at most 8 walls");
        Self {
            walls,
            bodies: Vec::new(),
            no_slip,
            pressure_gradient: hydrostatic,
            sources: Vec::new(),
            mirrors: Vec::new(),
            jacobians: Vec::new(),
            normals: Vec::new(),
            viscous_velocity: Vec::new(),
            fixed: Vec::new(),
            fixed_owner: Vec::new(),
            fixed_walls: false,
            fixed_density: 0.0,
            kernel: None,
            stencil_offsets: vec![0],
            stencil: Vec::new(),
            weights: Vec::new(),
            stencil_owner: Vec::new(),
            inverse_totals: Vec::new(),
        }
    }

    /// The same ghost set with `bodies` in the fluid too (at most 256).
    pub fn with_bodies(mut self, bodies: Vec<Body<D>>) -> Self {
        assert!(bodies.len() <= 256, "at most 256 bodies");
        self.bodies = bodies;
        self
    }

    /// The same ghost set with the fixed ghosts of its boxes: lattices of spacing about `dx`
    /// [m] within `layer` [m] of the fluid ([`crate::boundary::bodies::Shape::fixed_ghosts`]), each of
    /// mass `density` times its cell's volume, their states interpolated with `kernel`.
    pub fn with_fixed_ghosts(mut self, kernel: Kernel<D>, dx: f64, layer: f64, density: f64) -> Self {
        for (b, body) in self.bodies.iter().enumerate() {
            let ghosts = body.shape.fixed_ghosts(dx, layer);
            self.fixed_owner.extend(std::iter::repeat_n(FixedOwner::Body(b as u8), ghosts.len()));
            self.fixed.extend(ghosts);
        }
        self.kernel = Some(kernel);
        self.fixed_density = density;
        self.stencil_offsets = vec![0; self.fixed.len() + 1];
        self
    }

    /// The same ghost set with the planar walls held by fixed ghosts (Marrone et al. 2011)
    /// instead of mirror ghosts: for the domain box `min`–`max` [m], the fluid's lattice of
    /// spacing about `dx` [m] continued past each wall to `layer` [m] (past two walls at a
    /// corner), each ghost's image its mirror across every wall it lies past. Call before
    /// [`GhostWalls::with_fixed_ghosts`], which sets the interpolation kernel. The lattice
    /// under a box standing on a wall is left to the box's own ghosts.
    pub fn with_fixed_walls(mut self, min: &Vector<D>, max: &Vector<D>, dx: f64, layer: f64) -> Self {
        self.fixed_walls = true;
        let walled: [[bool; 2]; D] = std::array::from_fn(|a| {
            [false, true].map(|is_max| self.walls.iter().any(|w| w.axis == a && w.is_max_face == is_max))
        });
        let volume: f64 = crate::lattice::fitted_spacing(min, max, dx).iter().product();
        let boxes: Vec<_> = self.bodies.iter().filter_map(|b| b.shape.past_wall_region(layer)).collect();
        let (walls, fixed, owners) = (&self.walls, &mut self.fixed, &mut self.fixed_owner);
        crate::lattice::for_each_continued(min, max, dx, layer, &walled, |x| {
            let (mut image, mut reversed, mut past_walls, mut beyond_sq) = (x, 0u8, 0u8, 0.0);
            for (w, wall) in walls.iter().enumerate() {
                let depth = -wall.distance(&x);
                if depth > 0.0 {
                    wall.mirror_position(&mut image);
                    reversed |= 1 << wall.axis;
                    past_walls |= 1 << w;
                    beyond_sq += depth * depth;
                }
            }
            let under_a_box = boxes.iter().any(|(lo, hi)| (0..D).all(|a| x[a] > lo[a] && x[a] < hi[a]));
            if past_walls != 0 && beyond_sq.sqrt() < layer && !under_a_box {
                let reflection = Reflection::Axes(reversed);
                fixed.push(FixedGhost { position: x, image, reflection, past_wall: true, volume });
                owners.push(FixedOwner::Walls(past_walls));
            }
        });
        self
    }

    /// Whether the planar walls have fixed ghosts ([`GhostWalls::with_fixed_walls`]).
    pub fn has_fixed_walls(&self) -> bool {
        self.fixed_walls
    }

    /// Whether there are fixed ghosts (a box, or walls with fixed ghosts).
    pub fn has_fixed(&self) -> bool {
        !self.fixed.is_empty()
    }

    pub fn walls(&self) -> &[PlanarWall<D>] {
        &self.walls
    }

    pub fn bodies(&self) -> &[Body<D>] {
        &self.bodies
    }

    /// The body ghost `g` (counted from the start of the ghost range) belongs to, if it is a
    /// body ghost: a mirror image across the body, or a fixed ghost inside it (not one past a
    /// wall the box stands on, which stands for the wall).
    #[inline]
    pub fn body_of(&self, g: usize) -> Option<usize> {
        match self.mirrors.get(g) {
            Some(Mirror::Body(b)) => Some(*b as usize),
            Some(Mirror::Walls(_)) => None,
            None => match self.fixed_owner[g - self.mirrors.len()] {
                FixedOwner::Body(b) if !self.fixed[g - self.mirrors.len()].past_wall => Some(b as usize),
                _ => None,
            },
        }
    }

    /// Number of ghosts: the mirror ghosts, then the fixed ones.
    pub fn len(&self) -> usize {
        self.sources.len() + self.fixed.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Source fluid particle of each mirror ghost (the first `sources().len()` of the ghost
    /// range; the fixed ghosts follow and have none).
    pub fn sources(&self) -> &[u32] {
        &self.sources
    }

    /// The boxes' fixed ghosts' stencils and Shepard weights (empty without a box).
    pub fn fixed_stencils(&self) -> FixedStencils<'_> {
        FixedStencils { offsets: &self.stencil_offsets, members: &self.stencil, weights: &self.weights }
    }

    /// How each ghost's pressure follows from the fluid's ([`Coupling`]): what the PPE
    /// assembly and [`GhostWalls::update_pressures`] read.
    pub fn coupling(&self) -> Coupling<'_, D> {
        Coupling { mirror_sources: &self.sources, fixed: self.fixed_stencils(), hydrostatic: self.pressure_gradient }
    }

    /// Sets `ρ0 F` [Pa/m], the body force's hydrostatic correction, for a force that changes
    /// in time (`physics.body_force_of_t`).
    pub fn set_hydrostatic_gradient(&mut self, gradient: Option<Vector<D>>) {
        self.pressure_gradient = gradient;
    }

    /// `ρ0 F` [Pa/m] when a body force acts: a ghost's pressure is its source's plus
    /// `ρ0 F · (x_g − x_s)` (see [`GhostWalls::update_pressures`]).
    pub fn hydrostatic_gradient(&self) -> Option<Vector<D>> {
        self.pressure_gradient
    }

    /// Ghost velocities to use in the viscous term (same order as the ghost range).
    pub fn viscous_velocity(&self) -> &[Vector<D>] {
        &self.viscous_velocity
    }

    /// The PPE and pressure-gradient condition of a wall or body whose condition is `condition`.
    fn pressure_condition(&self, condition: WallCondition) -> WallCondition {
        match self.no_slip {
            NoSlipTreatment::ViscousOnly => WallCondition::FreeSlip,
            NoSlipTreatment::Everywhere => condition,
        }
    }

    /// The wall's impermeability, kinematically: a fluid particle that a step carried past a
    /// wall is put back at its mirror image and its velocity normal to the wall set to the
    /// wall's (zero). Returns the number of particles put back.
    ///
    /// Needed because a particle's repulsion by its own ghost vanishes at contact (the pair
    /// force `(p_i + p_g) V F r` goes to zero with the distance `r = 2d` to the image), so a
    /// particle at zero pressure (a surface particle at the toe of a dam-break surge) has
    /// nothing holding it above the floor against gravity. A particle inside a body is put
    /// back at its image across the surface, its velocity along the normal removed.
    pub fn put_back(&self, position: &mut [Vector<D>], velocity: &mut [Vector<D>]) -> usize {
        position
            .par_iter_mut()
            .zip(velocity.par_iter_mut())
            .map(|(x, u)| {
                let mut crossed = 0;
                for wall in &self.walls {
                    if wall.distance(x) < 0.0 {
                        wall.mirror_position(x);
                        u[wall.axis] = wall.velocity[wall.axis];
                        crossed = 1;
                    }
                }
                for body in &self.bodies {
                    if body.shape.signed_distance(x) < 0.0 {
                        let n = body.shape.normal(x);
                        *x = body.shape.mirror(x);
                        *u -= n * u.dot(&n);
                        crossed = 1;
                    }
                }
                crossed
            })
            .sum()
    }

    /// The fluid particle that has penetrated a wall or body, if any: `(particle, w)` with
    /// `w` a wall index, or the number of walls plus a body index.
    pub fn penetration(&self, position: &[Vector<D>]) -> Option<(usize, usize)> {
        let n_walls = self.walls.len();
        position.iter().enumerate().find_map(|(i, x)| {
            let wall = self.walls.iter().position(|wall| wall.distance(x) < 0.0);
            let body = || self.bodies.iter().position(|b| b.shape.signed_distance(x) < 0.0).map(|b| n_walls + b);
            wall.or_else(body).map(|w| (i, w))
        })
    }

    /// Rebuilds the ghost set from the fluid positions in `particles`: removes every ghost
    /// and mirrors each fluid particle closer than `layer` [m] to a wall across every
    /// combination of such walls (one wall per axis). Positions, velocities and pressures
    /// are set from the sources.
    pub fn generate(&mut self, particles: &mut Particles<D>, layer: f64) -> Result<(), ParticleError> {
        let fluid = particles.range(Kind::Fluid);
        self.select(&particles.position[fluid], layer);
        self.attach(particles)?;
        let ghosts = particles.range(Kind::Ghost);
        let (position, velocity, pressure) =
            (&mut particles.position, &mut particles.velocity, &mut particles.pressure);
        self.update_positions(position, ghosts.start);
        self.update_velocities(velocity, ghosts.start);
        self.update_pressures(pressure, position, ghosts.start);
        Ok(())
    }

    /// Chooses the ghosts (source and mirror set) for fluid particles at `fluid_positions`.
    ///
    /// A particle on a wall (closer than `1e-9` of the layer) is not mirrored across it: it is
    /// its own image, and a ghost would put a second particle at its position — a pair at
    /// distance zero and twice the mass there, which the PPE reads as compression.
    pub fn select(&mut self, fluid_positions: &[Vector<D>], layer: f64) {
        self.sources.clear();
        self.mirrors.clear();
        self.jacobians.clear();
        let on_wall = 1e-9 * layer;
        for (i, x) in fluid_positions.iter().enumerate() {
            let near: u8 = self
                .walls
                .iter()
                .enumerate()
                .filter(|(_, wall)| !self.fixed_walls && (on_wall..layer).contains(&wall.distance(x)))
                .fold(0, |mask, (w, _)| mask | (1 << w));
            // Every non-empty subset of the nearby walls with at most one wall per axis.
            let mut subset = near;
            while subset != 0 {
                if self.one_wall_per_axis(subset) {
                    self.sources.push(i as u32);
                    self.mirrors.push(Mirror::Walls(subset));
                    self.jacobians.push(1.0);
                }
                subset = (subset - 1) & near;
            }
            for (b, body) in self.bodies.iter().enumerate() {
                if body.shape.has_mirror_ghosts() && body.shape.signed_distance(x) < layer {
                    self.sources.push(i as u32);
                    self.mirrors.push(Mirror::Body(b as u8));
                    self.jacobians.push(body.shape.mirror_jacobian(x));
                }
            }
        }
        self.viscous_velocity.resize(self.len(), Vector::<D>::zeros());
        self.normals.resize(self.len(), Vector::<D>::zeros());
        // The fluid indices of the stencils change with the selection (the fluid may have
        // been sorted): empty until the list is built again.
        self.stencil_offsets.iter_mut().for_each(|o| *o = 0);
        self.stencil.clear();
        self.stencil_owner.clear();
        self.weights.clear();
    }

    /// Gathers each fixed ghost's stencil, the fluid particles `0..n_fluid` that `search` (just
    /// built) finds within its radius of the ghost's image, and weights them at `positions`.
    pub fn gather_stencils(&mut self, search: &NeighbourSearch<D>, n_fluid: usize, positions: &[Vector<D>]) {
        if self.fixed.is_empty() {
            return;
        }
        self.stencil.clear();
        self.stencil_owner.clear();
        self.stencil_offsets.clear();
        self.stencil_offsets.push(0);
        for (k, ghost) in self.fixed.iter().enumerate() {
            search.for_each_near(&ghost.image, |j| {
                if (j as usize) < n_fluid {
                    self.stencil.push(j);
                    self.stencil_owner.push(k as u32);
                }
            });
            self.stencil_offsets.push(self.stencil.len());
        }
        self.weigh_stencils(&positions[..n_fluid]);
    }

    /// The Shepard weights `W(x_m − x_j) / Σ_k W(x_m − x_k)` of each fixed ghost's stencil at
    /// the fluid positions `fluid`; all zero for an image with no fluid within the support.
    fn weigh_stencils(&mut self, fluid: &[Vector<D>]) {
        let Some(kernel) = self.kernel else { return };
        let Self { fixed, stencil_offsets, stencil, weights, stencil_owner, inverse_totals, .. } = self;
        weights.resize(stencil.len(), 0.0);
        let members = stencil.par_iter().zip(stencil_owner.par_iter());
        weights.par_iter_mut().zip(members).for_each(|(w, (&j, &k))| {
            *w = kernel.value((fixed[k as usize].image - fluid[j as usize]).norm());
        });
        inverse_totals.resize(fixed.len(), 0.0);
        let (offsets, unscaled) = (&*stencil_offsets, &*weights);
        inverse_totals.par_iter_mut().enumerate().for_each(|(k, inverse)| {
            let total: f64 = offsets.get(k + 1).map_or(0.0, |&end| unscaled[offsets[k]..end].iter().sum());
            *inverse = if total > 0.0 { 1.0 / total } else { 0.0 };
        });
        let inverse_totals = &*inverse_totals;
        weights.par_iter_mut().zip(stencil_owner.par_iter()).for_each(|(w, &k)| *w *= inverse_totals[k as usize]);
    }

    /// `Σ_j w_j f(j)` over fixed ghost `k`'s stencil.
    #[inline]
    fn interpolate<T>(&self, k: usize, zero: T, f: impl Fn(usize) -> T) -> T
    where
        T: std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
    {
        let range = self.stencil_offsets[k]..self.stencil_offsets[k + 1];
        self.stencil[range.clone()].iter().zip(&self.weights[range]).fold(zero, |sum, (&j, &w)| sum + f(j as usize) * w)
    }

    /// The velocity condition of fixed ghost `k`: its box's, or no slip if any wall it lies
    /// past is no-slip.
    fn fixed_condition(&self, k: usize) -> WallCondition {
        match self.fixed_owner[k] {
            FixedOwner::Body(b) => self.bodies[b as usize].condition,
            FixedOwner::Walls(mask) => {
                let no_slip = self
                    .walls
                    .iter()
                    .enumerate()
                    .any(|(w, wall)| mask & (1 << w) != 0 && wall.condition == WallCondition::NoSlip);
                if no_slip {
                    WallCondition::NoSlip
                } else {
                    WallCondition::FreeSlip
                }
            }
        }
    }

    /// A fixed ghost's velocity from the interpolated `u` under `condition`: free slip
    /// mirrors it as the image is mirrored, no slip reverses all of it.
    #[inline]
    fn fixed_velocity(u: Vector<D>, reflection: &Reflection<D>, condition: WallCondition) -> Vector<D> {
        match condition {
            WallCondition::FreeSlip => reflection.apply(u),
            WallCondition::NoSlip => -u,
        }
    }

    /// Replaces the ghost range of `particles` by the selected ghosts, each a copy of its
    /// source with its mass (so its volume) scaled by the mirror's Jacobian (mirror them with
    /// the `update_*` methods).
    pub fn attach(&self, particles: &mut Particles<D>) -> Result<(), ParticleError> {
        particles.clear_ghosts();
        for (&s, &jacobian) in self.sources.iter().zip(&self.jacobians) {
            let s = s as usize;
            let init = ParticleInit {
                position: particles.position[s],
                velocity: particles.velocity[s],
                mass: particles.mass[s] * jacobian,
                density: particles.density[s],
                pressure: particles.pressure[s],
            };
            particles.push(Kind::Ghost, init)?;
        }
        for ghost in &self.fixed {
            let init = ParticleInit {
                position: ghost.position,
                velocity: Vector::<D>::zeros(),
                mass: self.fixed_density * ghost.volume,
                density: self.fixed_density,
                pressure: 0.0,
            };
            particles.push(Kind::Ghost, init)?;
        }
        Ok(())
    }

    fn one_wall_per_axis(&self, mask: u8) -> bool {
        let mut axes = 0u8;
        for (w, wall) in self.walls.iter().enumerate() {
            if mask & (1 << w) != 0 {
                if axes & (1 << wall.axis) != 0 {
                    return false;
                }
                axes |= 1 << wall.axis;
            }
        }
        true
    }

    /// Sets the ghost positions `position[first..]` to the mirrors of their sources (and
    /// keeps the surface normal at each body ghost's source for the velocity mirrors).
    pub fn update_positions(&mut self, position: &mut [Vector<D>], first: usize) {
        for (g, (&s, &mirror)) in self.sources.iter().zip(&self.mirrors).enumerate() {
            let mut x = position[s as usize];
            match mirror {
                Mirror::Walls(mask) => {
                    for (w, wall) in self.walls.iter().enumerate() {
                        if mask & (1 << w) != 0 {
                            wall.mirror_position(&mut x);
                        }
                    }
                }
                Mirror::Body(b) => {
                    let shape = &self.bodies[b as usize].shape;
                    self.normals[g] = shape.normal(&x);
                    x = shape.mirror(&x);
                }
            }
            position[first + g] = x;
        }
        let base = first + self.sources.len();
        for (k, ghost) in self.fixed.iter().enumerate() {
            position[base + k] = ghost.position;
        }
        if !self.fixed.is_empty() {
            self.weigh_stencils(&position[..first]);
        }
    }

    /// Sets the ghost velocities `velocity[first..]` (PPE and pressure-gradient version) and
    /// the viscous-term version from the sources' velocities.
    pub fn update_velocities(&mut self, velocity: &mut [Vector<D>], first: usize) {
        self.update_velocities_with_offset(velocity, first, &Vector::<D>::zeros());
    }

    /// As [`GhostWalls::update_velocities`], mirroring `u − offset` and adding `offset` back
    /// to the PPE version. The predicted velocity `u* = u + F Δt + …` is mirrored with
    /// `offset = F Δt`: the body force's share is then uniform across the wall instead of
    /// reversed, because the hydrostatic pressure mirror already carries `∂p/∂n = ρ0 F · n`,
    /// and reversing it too would count the wall's reaction to `F` twice.
    pub fn update_velocities_with_offset(&mut self, velocity: &mut [Vector<D>], first: usize, offset: &Vector<D>) {
        let mut viscous = std::mem::take(&mut self.viscous_velocity);
        for (g, &s) in self.sources.iter().enumerate() {
            viscous[g] = self.mirrored_velocity(g, velocity[s as usize], false);
        }
        let n_mirror = self.sources.len();
        let sources = &*velocity;
        viscous[n_mirror..].par_iter_mut().zip(self.fixed.par_iter()).enumerate().for_each(|(k, (out, ghost))| {
            let u = self.interpolate(k, Vector::<D>::zeros(), |j| sources[j]);
            *out = Self::fixed_velocity(u, &ghost.reflection, self.fixed_condition(k));
        });
        self.viscous_velocity = viscous;
        self.mirror_velocities(velocity, first, offset);
    }

    /// The PPE and pressure-gradient version of the ghost velocities alone, `velocity[first..]`
    /// from the sources' `velocity` as [`GhostWalls::update_velocities_with_offset`] sets it,
    /// with nothing else changed (a measurement mirrors a velocity field of its own this way).
    pub fn mirror_velocities(&self, velocity: &mut [Vector<D>], first: usize, offset: &Vector<D>) {
        for (g, &s) in self.sources.iter().enumerate() {
            velocity[first + g] = self.mirrored_velocity(g, velocity[s as usize] - offset, true) + offset;
        }
        let (sources, fixed_velocity) = velocity.split_at_mut(first + self.sources.len());
        let fixed = fixed_velocity[..self.fixed.len()].par_iter_mut().zip(self.fixed.par_iter());
        fixed.enumerate().for_each(|(k, (out, ghost))| {
            let u = self.interpolate(k, Vector::<D>::zeros(), |j| sources[j]);
            let condition = self.pressure_condition(self.fixed_condition(k));
            *out = Self::fixed_velocity(u - offset, &ghost.reflection, condition) + offset;
        });
    }

    /// `u` mirrored across mirror ghost `g`'s walls (each in turn) or body by the velocity rule
    /// of the pressure side (`pressure_side`, [`NoSlipTreatment`]) or of the viscous term.
    fn mirrored_velocity(&self, g: usize, mut u: Vector<D>, pressure_side: bool) -> Vector<D> {
        let rule = |condition| if pressure_side { self.pressure_condition(condition) } else { condition };
        match self.mirrors[g] {
            Mirror::Walls(mask) => {
                for (w, wall) in self.walls.iter().enumerate() {
                    if mask & (1 << w) != 0 {
                        wall.mirror_velocity(&mut u, rule(wall.condition));
                    }
                }
                u
            }
            Mirror::Body(b) => mirror_velocity(&u, &self.normals[g], rule(self.bodies[b as usize].condition)),
        }
    }

    /// Sets the ghost vectors `values[first..]` to the mirror images of their sources' `v −
    /// offset` plus `offset` (the component normal to each wall of the mirror set reversed):
    /// how the gradient of a field mirrored symmetrically about a uniform gradient `offset`
    /// transforms — the density, whose ghosts carry the hydrostatic continuation of
    /// [`GhostWalls::update_pressures`], has `offset = ρ0 F / c0²`.
    pub fn mirror_vectors(&self, values: &mut [Vector<D>], first: usize, offset: &Vector<D>) {
        for (g, (&s, &mirror)) in self.sources.iter().zip(&self.mirrors).enumerate() {
            let mut value = values[s as usize] - offset;
            match mirror {
                Mirror::Walls(mask) => {
                    for (w, wall) in self.walls.iter().enumerate() {
                        if mask & (1 << w) != 0 {
                            value[wall.axis] = -value[wall.axis];
                        }
                    }
                }
                Mirror::Body(_) => value = reflect(&value, &self.normals[g]),
            }
            values[first + g] = value + offset;
        }
        let base = first + self.sources.len();
        for (k, ghost) in self.fixed.iter().enumerate() {
            let value = self.interpolate(k, Vector::<D>::zeros(), |j| values[j]) - offset;
            values[base + k] = ghost.reflection.apply(value) + offset;
        }
    }

    /// Sets the ghost pressures `pressure[first..]` from the sources, with the hydrostatic
    /// correction `ρ0 F · (x_g − x_s)` when a body force acts (positions must be current).
    pub fn update_pressures(&self, pressure: &mut [f64], position: &[Vector<D>], first: usize) {
        self.coupling().apply(pressure, position, first);
    }
}

/// How a wall treats the velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallCondition {
    /// Ghost velocities mirrored symmetrically (tangential kept, normal reversed).
    FreeSlip,
    /// Ghost velocities antisymmetric about the wall velocity (`u_g = 2 u_w − u`).
    NoSlip,
}

/// Where no-slip is imposed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoSlipTreatment {
    /// De Leffe et al.: no-slip in the viscous term only, free-slip for the PPE and the
    /// pressure gradient (the paper's choice, section 6.1).
    #[default]
    ViscousOnly,
    /// No-slip ghost velocities everywhere.
    Everywhere,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall(
        axis: usize,
        position: f64,
        is_max_face: bool,
        condition: WallCondition,
        velocity: [f64; 2],
    ) -> PlanarWall<2> {
        PlanarWall { axis, position, is_max_face, condition, velocity: Vector::<2>::from(velocity) }
    }

    fn fluid(points: &[([f64; 2], [f64; 2], f64)]) -> Particles<2> {
        let mut p = Particles::new();
        for (x, u, pressure) in points {
            let init = ParticleInit {
                position: Vector::<2>::from(*x),
                velocity: Vector::<2>::from(*u),
                mass: 1.0,
                density: 1000.0,
                pressure: *pressure,
            };
            p.push(Kind::Fluid, init).unwrap();
        }
        p
    }

    #[test]
    fn particles_past_a_wall_are_put_back_with_no_normal_velocity() {
        // Floor y = 0 and right wall x = 1; one particle inside, one under the floor, one past
        // the corner.
        let walls = vec![
            wall(1, 0.0, false, WallCondition::FreeSlip, [0.0, 0.0]),
            wall(0, 1.0, true, WallCondition::NoSlip, [0.0, 0.5]),
        ];
        let ghosts = GhostWalls::new(walls, NoSlipTreatment::ViscousOnly, None);
        let mut position =
            vec![Vector::<2>::new(0.5, 0.5), Vector::<2>::new(0.3, -0.01), Vector::<2>::new(1.02, -0.03)];
        let mut velocity = vec![Vector::<2>::new(1.0, -1.0), Vector::<2>::new(2.0, -3.0), Vector::<2>::new(4.0, -5.0)];
        assert_eq!(ghosts.put_back(&mut position, &mut velocity), 2);
        assert_eq!(
            position,
            vec![Vector::<2>::new(0.5, 0.5), Vector::<2>::new(0.3, 0.01), Vector::<2>::new(0.98, 0.03)]
        );
        // The tangential velocity is kept; the normal one becomes the wall's (zero).
        assert_eq!(velocity, vec![Vector::<2>::new(1.0, -1.0), Vector::<2>::new(2.0, 0.0), Vector::<2>::new(0.0, 0.0)]);
        assert!(ghosts.penetration(&position).is_none());
    }

    #[test]
    fn single_mirror_positions_and_velocities() {
        // Bottom no-slip wall at y = 0, lid at y = 1 moving at (1, 0).
        let walls = vec![
            wall(1, 0.0, false, WallCondition::NoSlip, [0.0, 0.0]),
            wall(1, 1.0, true, WallCondition::NoSlip, [1.0, 0.0]),
        ];
        let mut ghosts = GhostWalls::new(walls, NoSlipTreatment::ViscousOnly, None);
        let mut p =
            fluid(&[([0.5, 0.1], [0.3, 0.2], 5.0), ([0.5, 0.95], [0.4, -0.1], 7.0), ([0.5, 0.5], [0.0, 0.0], 0.0)]);
        ghosts.generate(&mut p, 0.2).unwrap();
        assert_eq!(p.count(Kind::Ghost), 2);
        let g = p.range(Kind::Ghost).start;
        // Bottom image.
        assert!((p.position[g] - Vector::<2>::new(0.5, -0.1)).norm() < 1e-15);
        assert!((p.velocity[g] - Vector::<2>::new(0.3, -0.2)).norm() < 1e-15, "free-slip for the PPE");
        assert!((ghosts.viscous_velocity()[0] - Vector::<2>::new(-0.3, -0.2)).norm() < 1e-15, "no-slip viscous");
        assert_eq!(p.pressure[g], 5.0);
        // Lid image: 2 u_w − u in the viscous term, symmetric for the PPE.
        assert!((p.position[g + 1] - Vector::<2>::new(0.5, 1.05)).norm() < 1e-15);
        assert!((p.velocity[g + 1] - Vector::<2>::new(0.4, 0.1)).norm() < 1e-15);
        assert!((ghosts.viscous_velocity()[1] - Vector::<2>::new(1.6, 0.1)).norm() < 1e-15);
    }

    #[test]
    fn corner_has_three_images_and_double_mirror_composes() {
        let walls = vec![
            wall(0, 0.0, false, WallCondition::NoSlip, [0.0, 0.0]),
            wall(1, 0.0, false, WallCondition::FreeSlip, [0.0, 0.0]),
        ];
        let mut ghosts = GhostWalls::new(walls, NoSlipTreatment::Everywhere, None);
        let mut p = fluid(&[([0.05, 0.08], [0.3, 0.2], 1.0)]);
        ghosts.generate(&mut p, 0.1).unwrap();
        assert_eq!(p.count(Kind::Ghost), 3);
        let images: Vec<(Vector<2>, Vector<2>)> =
            p.range(Kind::Ghost).map(|g| (p.position[g], p.velocity[g])).collect();
        let expect = [
            (Vector::<2>::new(-0.05, -0.08), Vector::<2>::new(-0.3, 0.2)), // no-slip then free-slip
            (Vector::<2>::new(0.05, -0.08), Vector::<2>::new(0.3, -0.2)),
            (Vector::<2>::new(-0.05, 0.08), Vector::<2>::new(-0.3, -0.2)),
        ];
        for (x, u) in expect {
            assert!(
                images.iter().any(|(gx, gu)| (gx - x).norm() < 1e-15 && (gu - u).norm() < 1e-15),
                "missing image {x:?} {u:?} in {images:?}"
            );
        }
    }

    #[test]
    fn a_3d_corner_has_seven_images() {
        let walls = (0..3)
            .map(|axis| PlanarWall {
                axis,
                position: 0.0,
                is_max_face: false,
                condition: WallCondition::FreeSlip,
                velocity: Vector::<3>::zeros(),
            })
            .collect();
        let mut ghosts = GhostWalls::new(walls, NoSlipTreatment::ViscousOnly, None);
        let mut p = Particles::<3>::new();
        let init = ParticleInit {
            position: Vector::<3>::new(0.01, 0.02, 0.03),
            velocity: Vector::<3>::new(1.0, 2.0, 3.0),
            mass: 1.0,
            density: 1000.0,
            pressure: 0.0,
        };
        p.push(Kind::Fluid, init).unwrap();
        ghosts.generate(&mut p, 0.1).unwrap();
        assert_eq!(p.count(Kind::Ghost), 7);
        // The triple image sits at −x with every velocity component reversed (free slip on
        // all three walls).
        let triple = p.range(Kind::Ghost).find(|&g| p.position[g].iter().all(|c| *c < 0.0)).unwrap();
        assert!((p.position[triple] + init.position).norm() < 1e-15);
        assert!((p.velocity[triple] + init.velocity).norm() < 1e-15);
    }

    #[test]
    fn hydrostatic_pressure_mirror() {
        let walls = vec![wall(1, 0.0, false, WallCondition::FreeSlip, [0.0, 0.0])];
        let rho_g = Vector::<2>::new(0.0, -1000.0 * 9.81);
        let mut ghosts = GhostWalls::new(walls, NoSlipTreatment::ViscousOnly, Some(rho_g));
        let mut p = fluid(&[([0.5, 0.02], [0.0, 0.0], 100.0)]);
        ghosts.generate(&mut p, 0.1).unwrap();
        let g = p.range(Kind::Ghost).start;
        // The ghost is 0.04 m lower: 0.04 ρ g higher pressure.
        assert!((p.pressure[g] - (100.0 + 0.04 * 9810.0)).abs() < 1e-9);
    }

    #[test]
    fn body_ghosts_mirror_across_the_circle_with_slip_and_no_slip_velocities() {
        use crate::boundary::bodies::{Body, Shape};
        let shape = Shape::Ball { centre: Vector::<2>::new(0.0, 0.0), radius: 0.5 };
        let body = Body { shape, condition: WallCondition::NoSlip };
        let mut ghosts = GhostWalls::new(Vec::new(), NoSlipTreatment::ViscousOnly, None).with_bodies(vec![body]);
        // At 45° above the disc, 0.1 off its surface, moving along +x; one far away.
        let d = std::f64::consts::FRAC_1_SQRT_2;
        let mut p = fluid(&[([0.6 * d, 0.6 * d], [1.0, 0.0], 3.0), ([2.0, 2.0], [1.0, 0.0], 0.0)]);
        ghosts.generate(&mut p, 0.2).unwrap();
        assert_eq!(p.count(Kind::Ghost), 1);
        let g = p.range(Kind::Ghost).start;
        assert_eq!(ghosts.body_of(0), Some(0));
        assert!((p.position[g] - Vector::<2>::new(0.4 * d, 0.4 * d)).norm() < 1e-14);
        // Free slip for the PPE (De Leffe): the normal component (1/√2 along n) reversed.
        assert!((p.velocity[g] - Vector::<2>::new(0.0, -1.0)).norm() < 1e-14, "{:?}", p.velocity[g]);
        // No slip in the viscous term.
        assert!((ghosts.viscous_velocity()[0] - Vector::<2>::new(-1.0, 0.0)).norm() < 1e-14);
        assert_eq!(p.pressure[g], 3.0);
        assert!((p.mass[g] - 0.4 / 0.6).abs() < 1e-14, "mass scaled by the Jacobian");
        // Normal components of a gradient reverse about the local normal too.
        let mut values = vec![Vector::<2>::new(1.0, 1.0), Vector::<2>::zeros(), Vector::<2>::zeros()];
        ghosts.mirror_vectors(&mut values, g, &Vector::<2>::zeros());
        assert!((values[g] + Vector::<2>::new(1.0, 1.0)).norm() < 1e-14);
        // A particle that ended a step inside is put back outside, its normal velocity removed.
        let mut x = vec![Vector::<2>::new(0.0, 0.45)];
        let mut u = vec![Vector::<2>::new(0.5, -2.0)];
        assert_eq!(ghosts.penetration(&x), Some((0, 0)));
        assert_eq!(ghosts.put_back(&mut x, &mut u), 1);
        assert!((x[0] - Vector::<2>::new(0.0, 0.55)).norm() < 1e-14);
        assert!((u[0] - Vector::<2>::new(0.5, 0.0)).norm() < 1e-14);
        assert!(ghosts.penetration(&x).is_none());
    }

    #[test]
    fn penetration_is_reported() {
        let walls = vec![wall(0, 1.0, true, WallCondition::FreeSlip, [0.0, 0.0])];
        let ghosts = GhostWalls::new(walls, NoSlipTreatment::ViscousOnly, None);
        let x = [Vector::<2>::new(0.5, 0.5), Vector::<2>::new(1.01, 0.5)];
        assert_eq!(ghosts.penetration(&x), Some((1, 0)));
        assert_eq!(ghosts.penetration(&x[..1]), None);
    }

    #[test]
    fn fixed_wall_ghosts_continue_the_lattice_past_each_wall_and_mirror_it_back() {
        // A unit box with walls on three sides and an open top, Δx = 0.1, a layer of 0.26 m:
        // three rows past each wall and, at each corner, the six points within 0.26 m of it.
        let walls = vec![
            wall(0, 0.0, false, WallCondition::FreeSlip, [0.0, 0.0]),
            wall(0, 1.0, true, WallCondition::NoSlip, [0.0, 0.0]),
            wall(1, 0.0, false, WallCondition::FreeSlip, [0.0, 0.0]),
        ];
        let (min, max) = (Vector::<2>::new(0.0, 0.0), Vector::<2>::new(1.0, 1.0));
        let ghosts = GhostWalls::new(walls, NoSlipTreatment::ViscousOnly, None).with_fixed_walls(&min, &max, 0.1, 0.26);
        assert!(ghosts.has_fixed_walls() && ghosts.has_fixed());
        assert_eq!(ghosts.fixed.len(), 3 * 10 * 3 + 2 * 6);
        let inside = |x: &Vector<2>| x.iter().all(|&c| (0.0..=1.0).contains(&c));
        for (ghost, owner) in ghosts.fixed.iter().zip(&ghosts.fixed_owner) {
            assert!(!inside(&ghost.position), "{ghost:?}");
            assert!(ghost.position.y < 1.0, "nothing past the open top: {ghost:?}");
            assert!(inside(&ghost.image), "{ghost:?}");
            assert!((ghost.volume - 0.01).abs() < 1e-15);
            // The image is the mirror across every wall the ghost lies past.
            let Reflection::Axes(reversed) = ghost.reflection else { panic!("a wall ghost mirrors along axes") };
            let mut mirrored = ghost.position;
            for a in 0..2 {
                if reversed & (1 << a) != 0 {
                    let face = if ghost.position[a] > 1.0 { 1.0 } else { 0.0 };
                    mirrored[a] = 2.0 * face - mirrored[a];
                }
            }
            assert!((mirrored - ghost.image).norm() < 1e-12, "{ghost:?}");
            let FixedOwner::Walls(mask) = *owner else { panic!("a wall ghost owned by a body: {owner:?}") };
            assert_eq!(mask.count_ones(), reversed.count_ones());
        }
        // A corner ghost under the no-slip right wall takes its condition; the floor alone is free-slip.
        let corner = ghosts.fixed.iter().position(|g| g.position.x > 1.0 && g.position.y < 0.0).unwrap();
        assert_eq!(ghosts.fixed_condition(corner), WallCondition::NoSlip);
        let floor = ghosts.fixed.iter().position(|g| g.reflection == Reflection::Axes(0b10)).unwrap();
        assert_eq!(ghosts.fixed_condition(floor), WallCondition::FreeSlip);
        // The walls are not mirrored any more: a particle near them has no mirror ghost.
        let mut with_fixed = ghosts;
        with_fixed.select(&[Vector::<2>::new(0.02, 0.03)], 0.26);
        assert!(with_fixed.sources().is_empty());
    }
}
