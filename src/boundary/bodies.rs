//! Rigid bodies immersed in the fluid (a cylinder in 2D, a sphere in 3D, a box in either, a
//! polygon in 2D, a triangle mesh from STL in 3D), their ghosts and the force the fluid exerts
//! on them. A body may stand on the walls, so it also serves as a wall that is not a face of the
//! domain (a sloped beach, the inner corner of an L-shaped tank).
//!
//! A body is described by its signed distance `φ(x)` (positive in the fluid, in m) and the
//! outward unit normal `n(x)` at the closest point of its surface.
//!
//! **Balls: mirror ghosts.** A fluid particle at `x` within the ghost layer is mirrored across
//! the surface to
//!
//! `x_g = x − 2 φ(x) n(x)`,
//!
//! the point as far inside the body as `x` is outside, on the same normal line. For a plane
//! this is the planar ghost of [`crate::boundary::ghosts`]. For a convex curved surface the mirror
//! map is not an isometry: the layer `0 < φ < δ` maps onto the thinner (in 2D, shorter) layer
//! `−δ < φ < 0`, and each ghost carries the volume of the image of its source's cell,
//! `V_g = J V_s` with `J = |det ∂x_g/∂x|`; for a ball of radius `R`, distance `r = R + φ`
//! from the centre, `J = ((R − φ)/(R + φ))^{D−1}`. Without it the ghosts of a cylinder at
//! `R = 10 Δx` would be up to 2× too dense next to the surface.
//!
//! **Boxes: fixed ghosts.** At a convex edge the mirror images are not reciprocal: fluid
//! particle `i` sees `j`'s image across one face while `j` sees `i`'s across the other, at a
//! different distance, and a tank at rest with a box on its floor starts to flow from the
//! box's top corners (measured on an earlier branch: 5 % of √(gH) after 0.5 s, for every
//! scheme). A box's ghosts are instead fixed particles on a lattice inside it, within the
//! ghost layer of its open faces: the fixed ghost particles of Marrone et al. (2011, δ-SPH).
//! Each has an interpolation point `x_m`, its mirror image across the nearest open face
//! (and across the walls its box stands on, for the lattice continued past them), in the
//! fluid. Its velocity is the fluid's there, by Shepard interpolation over the fluid,
//!
//! `u_m = Σ_j u_j W(x_m − x_j) / Σ_j W(x_m − x_j)`,
//!
//! mirrored by the rules below with the face normal; its pressure is the hydrostatic
//! continuation of each fluid neighbour, `p_g = Σ_j w_j (p_j + ρ0 F · (x_g − x_j))` with the
//! same weights (exact in a hydrostatic field). Every fluid particle sees the same ghosts, so
//! the pairs are reciprocal at edges and corners. The weights use the kernel alone: the fluid
//! particles of a scene all have the same mass.
//!
//! Ghost velocities, with `u_b = 0` (fixed bodies): free-slip `u_g = u − 2 (u · n) n`
//! (normal component reversed about the local normal), no-slip `u_g = −u`. As for planar
//! walls, De Leffe's split uses the no-slip rule in the viscous term only.
//!
//! **Polygons and meshes: fixed ghosts on the fluid's lattice.** A [`Shape::Surface`] (any
//! closed polygon or triangle mesh, convex or not) has fixed ghosts at the points of the fluid's
//! own lattice inside it within the ghost layer of its open facets, each mirrored across the
//! closest point `c` of them, `x_m = 2 c − x`, its vectors reflected about the normal there; the
//! fluid keeps every lattice point outside, so fluid and ghosts start as one lattice wherever
//! the surface cuts it (a tank at rest with a 1 : 2 beach stays at rest as well as without it,
//! `tests/integration/polygon_body.rs`).
//!
//! New shapes are new variants of [`Shape`]: each needs `φ`, `n`, and either the mirror
//! Jacobian `J` or a lattice of fixed ghosts.

use super::ghosts::WallCondition;
use crate::domain::Vector;
use crate::geometry::surface::Surface;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A body as a scene declares it (`bodies = [{ shape = "circle", … }]`): fixed, with mirror
/// ghosts (circle, sphere) or fixed ghosts (box, polygon, STL mesh).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum BodySpec {
    /// A circular cylinder along z in a 2D scene.
    Circle { centre: Vec<f64>, radius: f64, condition: WallCondition },
    /// A sphere in a 3D scene.
    Sphere { centre: Vec<f64>, radius: f64, condition: WallCondition },
    /// A box with faces normal to the axes, from `min` to `max` [m], in a 2D or 3D scene. It may
    /// stand on a wall (a face on a walled domain face is closed); its other faces keep two
    /// ghost layers off the domain's faces.
    Box { min: Vec<f64>, max: Vec<f64>, condition: WallCondition },
    /// A simple polygon in a 2D scene, its vertices [m] in order (either orientation): a sloped
    /// beach, a step, the inner wall of an L-shaped tank. Its edges on a walled domain face are
    /// closed; it has fixed ghosts inside it along its other edges.
    Polygon { vertices: Vec<Vec<f64>>, condition: WallCondition },
    /// A closed triangle mesh in a 3D scene: an STL file (binary or ASCII, its path relative to
    /// the scene file's directory), each vertex `v` placed at `scale v + offset` [m]. Its facets
    /// on a walled domain face are closed; it has fixed ghosts inside it along the others.
    Stl {
        file: std::path::PathBuf,
        #[serde(default = "crate::geometry::stl::unit_scale")]
        scale: f64,
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        offset: Vec<f64>,
        condition: WallCondition,
    },
}

impl BodySpec {
    /// The centre of the body [m] (a box's midpoint).
    pub fn centre(&self) -> Vec<f64> {
        self.bounding_ball().0
    }

    /// Moves the body by `shift` [m] along `axis`.
    pub fn translate(&mut self, axis: usize, shift: f64) {
        match self {
            BodySpec::Circle { centre, .. } | BodySpec::Sphere { centre, .. } => centre[axis] += shift,
            BodySpec::Box { min, max, .. } => {
                min[axis] += shift;
                max[axis] += shift;
            }
            BodySpec::Polygon { vertices, .. } => vertices.iter_mut().for_each(|v| v[axis] += shift),
            BodySpec::Stl { offset, .. } => {
                offset.resize(offset.len().max(axis + 1), 0.0);
                offset[axis] += shift;
            }
        }
    }

    /// A ball around the body: (centre, radius) [m]. An STL body's mesh is read for it; one
    /// that cannot be read (validation reports why) is a point at its offset.
    pub fn bounding_ball(&self) -> (Vec<f64>, f64) {
        match self {
            BodySpec::Stl { file, scale, offset, .. } => match crate::geometry::stl::read::<3>(file, *scale, offset) {
                Ok(surface) => {
                    let (min, max) = surface.bounds();
                    bounding_ball_of_box(min.as_slice(), max.as_slice())
                }
                Err(_) => ((0..3).map(|a| offset.get(a).copied().unwrap_or(0.0)).collect(), 0.0),
            },
            BodySpec::Circle { centre, radius, .. } | BodySpec::Sphere { centre, radius, .. } => {
                (centre.clone(), *radius)
            }
            BodySpec::Box { min, max, .. } => bounding_ball_of_box(min, max),
            BodySpec::Polygon { vertices, .. } => {
                let first = vertices.first().cloned().unwrap_or_default();
                let (min, max) = vertices.iter().fold((first.clone(), first), |(lo, hi), v| {
                    let lo = lo.iter().zip(v).map(|(a, b)| a.min(*b)).collect();
                    let hi = hi.iter().zip(v).map(|(a, b)| a.max(*b)).collect();
                    (lo, hi)
                });
                bounding_ball_of_box(&min, &max)
            }
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            BodySpec::Circle { .. } => "circle",
            BodySpec::Sphere { .. } => "sphere",
            BodySpec::Box { .. } => "box",
            BodySpec::Polygon { .. } => "polygon",
            BodySpec::Stl { .. } => "stl",
        }
    }
}

/// The ball through the corners of the box `min`–`max`: (centre, radius) [m].
fn bounding_ball_of_box(min: &[f64], max: &[f64]) -> (Vec<f64>, f64) {
    let centre = min.iter().zip(max).map(|(a, b)| 0.5 * (a + b)).collect();
    let half_diagonal = 0.5 * min.iter().zip(max).map(|(a, b)| (b - a) * (b - a)).sum::<f64>().sqrt();
    (centre, half_diagonal)
}

/// The geometry of a body.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape<const D: usize> {
    /// A disc in 2D (the cross-section of an infinitely long cylinder), a ball in 3D.
    Ball {
        /// Centre [m].
        centre: Vector<D>,
        /// Radius [m].
        radius: f64,
    },
    /// A box with faces normal to the axes.
    Cuboid {
        /// Lower corner [m].
        min: Vector<D>,
        /// Upper corner [m].
        max: Vector<D>,
        /// Per axis, whether the min and the max face lie on a wall (no fluid beyond them).
        closed: [[bool; 2]; D],
    },
    /// A polygon (2D) or a closed triangle mesh (3D), with fixed ghosts: a lattice inside it
    /// within the ghost layer of its open facets (those not on a wall), each mirrored across
    /// the closest point of them.
    Surface {
        surface: Arc<Surface<D>>,
        /// Within this distance of the surface's bounding box the signed distance is exact;
        /// beyond it, the distance to the box, a lower bound (so that a particle far from the
        /// body costs no search of its facets) [m].
        reach: f64,
        /// The fluid lattice's origin: the fixed ghosts are the points `origin + (k + ½) Δx` of
        /// the fluid's own lattice inside the body, so that fluid and ghosts start as one
        /// lattice however the surface cuts it [m].
        origin: Vector<D>,
    },
}

/// A fixed ghost of a box, or of a wall with fixed ghosts: a particle at a fixed place inside
/// the solid whose state is the fluid's at its interpolation point, mirrored (see the module
/// documentation and [`crate::boundary::ghosts::GhostWalls::with_fixed_walls`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedGhost<const D: usize> {
    /// Where it is [m].
    pub position: Vector<D>,
    /// Its mirror image in the fluid, where the state is interpolated [m].
    pub image: Vector<D>,
    /// How the image is mirrored, so how vectors (the velocity by the free-slip rule) are.
    pub reflection: Reflection<D>,
    /// Whether it lies past a wall (one the box stands on, or a wall's own ghost): it then stands
    /// for that wall, not for a box, in the box's load.
    pub past_wall: bool,
    /// Volume of its lattice cell [m^D].
    pub volume: f64,
}

/// How a fixed ghost's image is mirrored, and so how a vector at the image is carried to the
/// ghost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reflection<const D: usize> {
    /// Across the planes normal to the axes whose bits are set (a box's faces, the walls): those
    /// components reversed.
    Axes(u8),
    /// Across the plane through the closest surface point with this unit normal (a facet of a
    /// polygon or mesh, or the direction from an edge or vertex): `v − 2 (v · n) n`.
    Across(Vector<D>),
}

impl<const D: usize> Reflection<D> {
    /// `v` mirrored.
    #[inline]
    pub fn apply(&self, mut v: Vector<D>) -> Vector<D> {
        match self {
            Reflection::Axes(mask) => {
                for a in 0..D {
                    if mask & (1 << a) != 0 {
                        v[a] = -v[a];
                    }
                }
                v
            }
            Reflection::Across(n) => reflect(&v, n),
        }
    }
}

impl<const D: usize> Shape<D> {
    /// Signed distance to the surface `φ(x)` [m], positive outside the body (in the fluid).
    /// Inside a box, minus the distance to its nearest open face.
    #[inline]
    pub fn signed_distance(&self, x: &Vector<D>) -> f64 {
        match self {
            Shape::Ball { centre, radius } => (x - centre).norm() - radius,
            Shape::Cuboid { min, max, .. } => {
                let outside = (x - x.zip_zip_map(min, max, |v, lo, hi| v.clamp(lo, hi))).norm();
                if outside > 0.0 {
                    outside
                } else {
                    -self.nearest_open_face(x).map_or(0.0, |(_, _, depth)| depth)
                }
            }
            Shape::Surface { surface, reach, .. } => {
                let outside_box = surface.distance_to_bounds(x);
                if outside_box > *reach {
                    return outside_box;
                }
                match surface.closest(x, false) {
                    Some(c) if (x - c.point).dot(&c.pseudonormal) < 0.0 => {
                        -surface.closest(x, true).map_or(0.0, |open| open.distance)
                    }
                    Some(c) => c.distance,
                    None => outside_box,
                }
            }
        }
    }

    /// The open face of a box nearest to `x`, as (axis, is the max face, distance of `x`
    /// inside its plane [m]); `None` for a ball.
    fn nearest_open_face(&self, x: &Vector<D>) -> Option<(usize, bool, f64)> {
        let Shape::Cuboid { min, max, closed } = self else { return None };
        let mut nearest: Option<(usize, bool, f64)> = None;
        for a in 0..D {
            for (is_max, depth) in [(false, x[a] - min[a]), (true, max[a] - x[a])] {
                if !closed[a][is_max as usize] && nearest.is_none_or(|(_, _, d)| depth < d) {
                    nearest = Some((a, is_max, depth));
                }
            }
        }
        nearest
    }

    /// Outward unit normal of the surface point closest to `x`. At the centre of a ball,
    /// where every direction is closest, the first axis; outside a box's edge or corner, the
    /// direction from the edge or corner.
    #[inline]
    pub fn normal(&self, x: &Vector<D>) -> Vector<D> {
        let first_axis = || {
            let mut e = Vector::<D>::zeros();
            e[0] = 1.0;
            e
        };
        match self {
            Shape::Ball { centre, .. } => {
                let r = x - centre;
                let length = r.norm();
                if length > 0.0 {
                    r / length
                } else {
                    first_axis()
                }
            }
            Shape::Cuboid { min, max, .. } => {
                let offset = x - x.zip_zip_map(min, max, |v, lo, hi| v.clamp(lo, hi));
                let length = offset.norm();
                if length > 0.0 {
                    return offset / length;
                }
                match self.nearest_open_face(x) {
                    Some((axis, is_max, _)) => {
                        let mut n = Vector::<D>::zeros();
                        n[axis] = if is_max { 1.0 } else { -1.0 };
                        n
                    }
                    None => first_axis(),
                }
            }
            Shape::Surface { surface, .. } => {
                let nearest = surface.closest(x, false);
                let inside = nearest.is_some_and(|c| (x - c.point).dot(&c.pseudonormal) < 0.0);
                let nearest = if inside { surface.closest(x, true) } else { nearest };
                match nearest {
                    Some(c) if c.distance > 0.0 => (x - c.point) / if inside { -c.distance } else { c.distance },
                    Some(c) => surface.normal(c.facet),
                    None => first_axis(),
                }
            }
        }
    }

    /// The mirror image `x − 2 φ(x) n(x)` of `x` across the surface [m]: inside a box, across
    /// its nearest open face.
    #[inline]
    pub fn mirror(&self, x: &Vector<D>) -> Vector<D> {
        x - self.normal(x) * (2.0 * self.signed_distance(x))
    }

    /// `J = |det ∂x_g/∂x|`, the ratio of a mirror ghost's volume to its source's
    /// (dimensionless). For a ball, `((R − φ)/(R + φ))^{D−1}`; zero where the image reaches
    /// the centre. A box has no mirror ghosts: 1.
    #[inline]
    pub fn mirror_jacobian(&self, x: &Vector<D>) -> f64 {
        match self {
            Shape::Ball { radius, .. } => {
                let phi = self.signed_distance(x);
                ((radius - phi) / (radius + phi)).max(0.0).powi(D as i32 - 1)
            }
            Shape::Cuboid { .. } | Shape::Surface { .. } => 1.0,
        }
    }

    /// Whether fluid particles near the body are mirrored across it (a ball); a box has fixed
    /// ghosts instead ([`Shape::fixed_ghosts`]).
    pub fn has_mirror_ghosts(&self) -> bool {
        matches!(self, Shape::Ball { .. })
    }

    /// The region past the walls a box stands on that its fixed ghosts fill to `layer` [m]:
    /// its extent continued by `layer` beyond each closed face, as `(min, max)` [m]; `None` for
    /// a body that stands on no wall. Fixed wall ghosts leave it to the box.
    pub fn past_wall_region(&self, layer: f64) -> Option<(Vector<D>, Vector<D>)> {
        let Shape::Cuboid { min, max, closed } = self else { return None };
        if !closed.iter().flatten().any(|&c| c) {
            return None;
        }
        let lo = Vector::<D>::from_fn(|a, _| if closed[a][0] { min[a] - layer } else { min[a] });
        let hi = Vector::<D>::from_fn(|a, _| if closed[a][1] { max[a] + layer } else { max[a] });
        Some((lo, hi))
    }

    /// The fixed ghosts of a box (none for a ball): the points of a lattice of spacing about
    /// `dx` aligned with the box, `(k + ½) s_a` from its lower corner with `s_a = L_a /
    /// round(L_a / dx)` along axis `a`, that lie within `layer` [m] of the fluid. Past a closed
    /// face the lattice continues for a layer, so that the support of a fluid particle in the
    /// concave corner between the box and its wall is filled; those ghosts are mirrored across
    /// the wall too.
    ///
    /// A polygon's or mesh's fixed ghosts are the points `origin + (k + ½) Δx` of the fluid's
    /// lattice that lie inside it and within `layer` of an open facet, each mirrored
    /// across the closest point `c` of the open facets: image `2 c − x`, vectors reflected about
    /// the normal `(c − x)/|c − x|` (at an edge or a vertex, the direction to it).
    pub fn fixed_ghosts(&self, dx: f64, layer: f64) -> Vec<FixedGhost<D>> {
        if let Shape::Surface { surface, origin, .. } = self {
            let (min, max) = surface.bounds();
            // The lattice cells from the one holding `min` to the one holding `max`.
            let from = min.zip_map(origin, |m, o| o + ((m - o) / dx).floor() * dx);
            let to = max.zip_map(origin, |m, o| o + ((m - o) / dx).floor() * dx + dx);
            let volume = dx.powi(D as i32);
            let inside = crate::lattice::regular(&from, &to, dx).into_iter().filter(|x| surface.contains(x));
            return inside
                .filter_map(|x| {
                    let c = surface.closest(&x, true).filter(|c| c.distance < layer)?;
                    let n = if c.distance > 0.0 { (c.point - x) / c.distance } else { surface.normal(c.facet) };
                    let image = c.point * 2.0 - x;
                    Some(FixedGhost { position: x, image, reflection: Reflection::Across(n), past_wall: false, volume })
                })
                .collect();
        }
        let Shape::Cuboid { min, max, closed } = self else { return Vec::new() };
        let volume: f64 = crate::lattice::fitted_spacing(min, max, dx).iter().product();
        let mut ghosts = Vec::new();
        crate::lattice::for_each_continued(min, max, dx, layer, closed, |x| {
            let Some((axis, is_max, depth)) = self.nearest_open_face(&x) else { return };
            let past: f64 = (0..D)
                .map(|a| {
                    let beyond = (min[a] - x[a]).max(x[a] - max[a]).max(0.0);
                    beyond * beyond
                })
                .sum();
            if (depth * depth + past).sqrt() < layer {
                let mut image = x;
                let face = if is_max { max[axis] } else { min[axis] };
                image[axis] = 2.0 * face - x[axis];
                let mut reversed = 1u8 << axis;
                let past_wall = past > 0.0;
                for a in 0..D {
                    if x[a] < min[a] {
                        image[a] = 2.0 * min[a] - image[a];
                        reversed |= 1 << a;
                    } else if x[a] > max[a] {
                        image[a] = 2.0 * max[a] - image[a];
                        reversed |= 1 << a;
                    }
                }
                let reflection = Reflection::Axes(reversed);
                ghosts.push(FixedGhost { position: x, image, reflection, past_wall, volume });
            }
        });
        ghosts
    }

    /// Points on `layers` layers parallel to the surface of a ball, at distances `(k + ½) Δx`
    /// for `k = 0 … layers − 1`, spaced about `Δx` along each layer: the body-fitted start
    /// of the fluid next to the body. A lattice cut by the surface leaves gaps between the
    /// first particles and the surface that vary from 0 to Δx around it, and with them the
    /// kernel sums across the surface: a cylinder of R = 10 Δx cut from a lattice off its
    /// symmetry points feels a net force of a third of p D in fluid at uniform pressure p
    /// (measured: 3346 N/m at p = 10⁴ Pa, D = 1 m, Δx = 0.05 m, centre (2.013, 1.968)); on
    /// fitted layers the gap is ½ Δx everywhere and that force is 10⁻¹¹ N/m
    /// (`tests/integration/bodies.rs`). In 2D the layers
    /// are circles of `round(2π r/Δx)` points, alternate ones staggered by half a spacing; in
    /// 3D spherical Fibonacci lattices of `round(4π r²/Δx²)` points. A box has planar faces,
    /// and the fluid lattice is kept to its first point off them (none fitted).
    pub fn fitted_layers(&self, dx: f64, layers: usize) -> Vec<Vector<D>> {
        let Shape::Ball { centre, radius } = self else { return Vec::new() };
        let mut points = Vec::new();
        for k in 0..layers {
            let r = radius + (k as f64 + 0.5) * dx;
            match D {
                2 => {
                    let n = (2.0 * std::f64::consts::PI * r / dx).round().max(1.0) as usize;
                    let stagger = 0.5 * (k % 2) as f64;
                    for j in 0..n {
                        let angle = 2.0 * std::f64::consts::PI * (j as f64 + stagger) / n as f64;
                        let mut x = *centre;
                        x[0] += r * angle.cos();
                        x[1] += r * angle.sin();
                        points.push(x);
                    }
                }
                3 => {
                    let n = (4.0 * std::f64::consts::PI * r * r / (dx * dx)).round().max(1.0) as usize;
                    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
                    for j in 0..n {
                        let z = 1.0 - 2.0 * (j as f64 + 0.5) / n as f64;
                        let ring = (1.0 - z * z).sqrt();
                        let angle = golden * j as f64;
                        let mut x = *centre;
                        x[0] += r * ring * angle.cos();
                        x[1] += r * ring * angle.sin();
                        x[2] += r * z;
                        points.push(x);
                    }
                }
                _ => {}
            }
        }
        points
    }

    /// The centre [m].
    pub fn centre(&self) -> Vector<D> {
        match self {
            Shape::Ball { centre, .. } => *centre,
            Shape::Cuboid { min, max, .. } => (min + max) * 0.5,
            Shape::Surface { surface, .. } => {
                let (min, max) = surface.bounds();
                (min + max) * 0.5
            }
        }
    }
}

/// A fixed body and its wall condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Body<const D: usize> {
    pub shape: Shape<D>,
    pub condition: WallCondition,
}

/// The ghost velocity of a source velocity `u` across a fixed surface of outward unit normal
/// `n` at the source, under `condition` [m/s]: free-slip `u − 2 (u · n) n`, no-slip `−u`.
#[inline]
pub fn mirror_velocity<const D: usize>(u: &Vector<D>, n: &Vector<D>, condition: WallCondition) -> Vector<D> {
    match condition {
        WallCondition::FreeSlip => reflect(u, n),
        WallCondition::NoSlip => -u,
    }
}

/// `v − 2 (v · n) n`: `v` with its component along the unit vector `n` reversed.
#[inline]
pub fn reflect<const D: usize>(v: &Vector<D>, n: &Vector<D>) -> Vector<D> {
    v - n * (2.0 * v.dot(n))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc() -> Shape<2> {
        Shape::Ball { centre: Vector::<2>::new(1.0, 2.0), radius: 0.5 }
    }

    #[test]
    fn mirror_of_a_point_across_a_circle() {
        let shape = disc();
        // 0.1 outside along a diagonal: the image is 0.1 inside on the same ray.
        let dir = Vector::<2>::new(3.0, 4.0) / 5.0;
        let x = shape.centre() + dir * 0.6;
        let g = shape.mirror(&x);
        assert!((g - (shape.centre() + dir * 0.4)).norm() < 1e-14, "{g:?}");
        assert!((shape.signed_distance(&x) - 0.1).abs() < 1e-14);
        assert!((shape.signed_distance(&g) + 0.1).abs() < 1e-14);
        // A point on the surface is its own image; the mirror of the mirror is the point.
        let on = shape.centre() + Vector::<2>::new(0.0, -0.5);
        assert!((shape.mirror(&on) - on).norm() < 1e-14);
        assert!((shape.mirror(&g) - x).norm() < 1e-14);
        // The image's cell is shorter along the surface by (R − φ)/(R + φ) = 0.4/0.6.
        assert!((shape.mirror_jacobian(&x) - 0.4 / 0.6).abs() < 1e-14);
        // In 3D the area ratio is squared.
        let ball = Shape::Ball { centre: Vector::<3>::zeros(), radius: 0.5 };
        let x3 = Vector::<3>::new(0.0, 0.0, 0.6);
        assert!((ball.mirror(&x3) - Vector::<3>::new(0.0, 0.0, 0.4)).norm() < 1e-14);
        assert!((ball.mirror_jacobian(&x3) - (0.4f64 / 0.6).powi(2)).abs() < 1e-14);
    }

    #[test]
    fn mirror_jacobian_is_the_area_ratio_of_the_image() {
        // The image of a small square of side s at distance φ: measure its area directly.
        let shape = disc();
        let (x, s) = (shape.centre() + Vector::<2>::new(0.3, 0.6), 1e-4);
        let corners =
            [[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]].map(|[a, b]| shape.mirror(&(x + Vector::<2>::new(a, b))));
        let area = 0.5
            * (0..4)
                .map(|k| {
                    let (p, q) = (corners[k], corners[(k + 1) % 4]);
                    p[0] * q[1] - q[0] * p[1]
                })
                .sum::<f64>()
                .abs();
        let centre = x + Vector::<2>::new(0.5 * s, 0.5 * s);
        assert!((area / (s * s) - shape.mirror_jacobian(&centre)).abs() < 1e-4, "{}", area / (s * s));
    }

    /// A 2D box 0.4 × 0.3 on the floor (its min face on axis 1 closed).
    fn step() -> Shape<2> {
        Shape::Cuboid {
            min: Vector::<2>::new(0.8, 0.0),
            max: Vector::<2>::new(1.2, 0.3),
            closed: [[false, false], [true, false]],
        }
    }

    #[test]
    fn distance_normal_and_mirror_of_a_box() {
        let shape = step();
        let at = |x: f64, y: f64| Vector::<2>::new(x, y);
        // Above the top face; beside a side face; off the top corner (the normal from the corner).
        assert!((shape.signed_distance(&at(1.0, 0.4)) - 0.1).abs() < 1e-14);
        assert!((shape.normal(&at(1.0, 0.4)) - at(0.0, 1.0)).norm() < 1e-14);
        assert!((shape.signed_distance(&at(1.25, 0.1)) - 0.05).abs() < 1e-14);
        assert!((shape.signed_distance(&at(1.23, 0.34)) - 0.05).abs() < 1e-14);
        assert!((shape.normal(&at(1.23, 0.34)) - at(0.6, 0.8)).norm() < 1e-14);
        assert!((shape.mirror(&at(1.23, 0.34)) - at(1.17, 0.26)).norm() < 1e-14);
        // Inside: minus the distance to the nearest open face (not the closed floor), and the
        // mirror across it.
        assert!((shape.signed_distance(&at(1.0, 0.02)) + 0.2).abs() < 1e-14, "the floor is closed");
        assert!((shape.signed_distance(&at(1.15, 0.1)) + 0.05).abs() < 1e-14);
        assert!((shape.normal(&at(1.15, 0.1)) - at(1.0, 0.0)).norm() < 1e-14);
        assert!((shape.mirror(&at(1.15, 0.1)) - at(1.25, 0.1)).norm() < 1e-14);
        assert!((shape.mirror(&at(1.0, 0.27)) - at(1.0, 0.33)).norm() < 1e-14);
    }

    #[test]
    fn the_fixed_ghosts_of_a_box_fill_the_layer_once_and_mirror_into_the_fluid() {
        let (shape, dx, layer) = (step(), 0.02, 0.05);
        let ghosts = shape.fixed_ghosts(dx, layer);
        // A lattice of 20 × 15 cells of 0.02 m, and 3 more rows past the floor.
        for g in &ghosts {
            assert!((g.volume - dx * dx).abs() < 1e-15);
            let x = g.position;
            assert!(x[0] > 0.8 && x[0] < 1.2 && x[1] < 0.3 && x[1] > -layer, "{x:?}");
            // The image is outside the box and above the floor, as far from the box as the
            // ghost is inside it.
            let image = g.image;
            assert!(shape.signed_distance(&image) > 0.0 && image[1] > 0.0, "{x:?} → {image:?}");
            assert_eq!(g.past_wall, x[1] < 0.0);
            let Reflection::Axes(reversed) = g.reflection else { panic!("a box's ghosts mirror along axes") };
            assert_eq!(reversed & 0b10 != 0, x[1] < 0.0 || (0.3 - x[1]) < (x[0] - 0.8).min(1.2 - x[0]));
        }
        // Under the middle of the top face the layer holds the rows within 0.05 m: 0.29, 0.27
        // and 0.25 lie within it, 0.23 does not.
        let column: Vec<f64> =
            ghosts.iter().filter(|g| (g.position[0] - 1.01).abs() < 1e-9).map(|g| g.position[1]).collect();
        let below_top: Vec<f64> = column.iter().copied().filter(|&y| y > 0.0).collect();
        assert_eq!(below_top.len(), 3, "{column:?}");
        assert!(below_top.iter().zip([0.25, 0.27, 0.29]).all(|(a, b)| (a - b).abs() < 1e-12), "{column:?}");
        // Far from the side faces no ghost lies past the floor (the fluid is more than a layer away).
        assert_eq!(column.len(), 3, "{column:?}");
        // Next to a side face the lattice continues past the floor, to within a layer of the
        // fluid beside the box.
        let beside: Vec<f64> = ghosts
            .iter()
            .filter(|g| (g.position[0] - 1.19).abs() < 1e-9 && g.position[1] < 0.0)
            .map(|g| g.position[1])
            .collect();
        assert_eq!(beside.len(), 2, "{beside:?}: −0.01 and −0.03 lie within 0.05 of (1.2, 0)");
    }

    #[test]
    fn ghost_velocities_for_slip_and_no_slip() {
        let shape = disc();
        let x = shape.centre() + Vector::<2>::new(0.0, 0.55); // above the disc: n = +y
        let u = Vector::<2>::new(2.0, 0.5);
        let n = shape.normal(&x);
        // Free slip: tangential (x) kept, normal (y) reversed.
        let slip = mirror_velocity(&u, &n, WallCondition::FreeSlip);
        assert!((slip - Vector::<2>::new(2.0, -0.5)).norm() < 1e-14, "{slip:?}");
        // No slip: reversed, so the mean of source and ghost, the wall velocity, is zero.
        let no_slip = mirror_velocity(&u, &n, WallCondition::NoSlip);
        assert!((no_slip + u).norm() < 1e-14);
        // On an oblique normal the normal component flips and the tangential one stays.
        let x = shape.centre() + Vector::<2>::new(0.6, 0.8) * 0.55;
        let n = shape.normal(&x);
        let slip = mirror_velocity(&u, &n, WallCondition::FreeSlip);
        let t = Vector::<2>::new(-n[1], n[0]);
        assert!((slip.dot(&n) + u.dot(&n)).abs() < 1e-14);
        assert!((slip.dot(&t) - u.dot(&t)).abs() < 1e-14);
    }
}
