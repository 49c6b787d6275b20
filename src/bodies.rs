//! Rigid bodies immersed in the fluid (a cylinder in 2D, a sphere in 3D), their ghost mirror
//! and the force the fluid exerts on them.
//!
//! A body is described by its signed distance `φ(x)` (positive in the fluid, in m) and the
//! outward unit normal `n(x)` at the closest point of its surface. A fluid particle at `x`
//! within the ghost layer is mirrored across the surface to
//!
//! `x_g = x − 2 φ(x) n(x)`,
//!
//! the point as far inside the body as `x` is outside, on the same normal line. For a plane
//! this is the planar ghost of [`crate::ghosts`]. For a convex curved surface the mirror
//! map is not an isometry: the layer `0 < φ < δ` maps onto the thinner (in 2D, shorter) layer
//! `−δ < φ < 0`, and each ghost carries the volume of the image of its source's cell,
//! `V_g = J V_s` with `J = |det ∂x_g/∂x|`; for a ball of radius `R`, distance `r = R + φ`
//! from the centre, `J = ((R − φ)/(R + φ))^{D−1}`. Without it the ghosts of a cylinder at
//! `R = 10 Δx` would be up to 2× too dense next to the surface.
//!
//! Ghost velocities, with `u_b = 0` (fixed bodies): free-slip `u_g = u − 2 (u · n) n`
//! (normal component reversed about the local normal), no-slip `u_g = −u`. As for planar
//! walls, De Leffe's split uses the no-slip rule in the viscous term only.
//!
//! New convex shapes are new variants of [`Shape`]: each needs `φ`, `n` and `J`.

use crate::domain::Vector;
use crate::ghosts::GhostWalls;
use crate::operators::Sph;
use crate::scene::{invalid, Scene, SceneError, WallCondition};
use crate::simulation::World;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// A body as a scene declares it (`bodies = [{ shape = "circle", … }]`): fixed, its fluid
/// ghosts mirrored across its surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum BodySpec {
    /// A circular cylinder along z in a 2D scene.
    Circle { centre: Vec<f64>, radius: f64, condition: WallCondition },
    /// A sphere in a 3D scene.
    Sphere { centre: Vec<f64>, radius: f64, condition: WallCondition },
}

impl BodySpec {
    /// Checks body `k` against the scene: shape and dimension, a positive radius larger than
    /// the ghost layer `layer` [m], and the body with its layer inside the domain, off every
    /// wall and off the other bodies. Errors name `bodies[k].<key>`.
    pub fn validate(&self, scene: &Scene, k: usize, layer: f64) -> Result<(), SceneError> {
        let key = format!("bodies[{k}]");
        let (BodySpec::Circle { centre, radius, .. } | BodySpec::Sphere { centre, radius, .. }) = self;
        let needs = match self {
            BodySpec::Circle { .. } => 2,
            BodySpec::Sphere { .. } => 3,
        };
        if scene.dimension != needs {
            return Err(invalid(
                format!("{key}.shape"),
                format!("a {} is a {needs}D body, the scene is {}D", self.name(), scene.dimension),
            ));
        }
        scene.check_vector(&format!("{key}.centre"), centre)?;
        if !(radius.is_finite() && *radius > layer) {
            return Err(invalid(
                format!("{key}.radius"),
                format!(
                    "must be larger than the ghost layer (kernel support + skin, {layer:.4e} m): the mirror across \
                     the surface would pass the centre; got {radius}"
                ),
            ));
        }
        let periodic = scene.periodic();
        for a in 0..scene.dimension {
            for (end, face) in [("min", scene.domain.min[a]), ("max", scene.domain.max[a])] {
                // On a periodic axis the body must keep its layer off the seam too (ghosts
                // are not wrapped across it); on a walled or open one off the face.
                if (centre[a] - face).abs() < radius + 2.0 * layer {
                    let what = if periodic[a] { "periodic seam" } else { "face" };
                    return Err(invalid(
                        format!("{key}.centre[{a}]"),
                        format!(
                            "the body and its ghost layers come closer than 2 layers ({:.4e} m) to the domain's {end} \
                             {what} on axis {a}",
                            2.0 * layer
                        ),
                    ));
                }
            }
        }
        for (other, body) in scene.bodies.iter().enumerate().take(k) {
            let (BodySpec::Circle { centre: c, radius: r, .. } | BodySpec::Sphere { centre: c, radius: r, .. }) = body;
            let distance = centre.iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
            if distance < radius + r + 2.0 * layer {
                return Err(invalid(
                    format!("{key}.centre"),
                    format!("body {k} and body {other} come closer than 2 ghost layers: ghosts of two bodies do not combine"),
                ));
            }
        }
        Ok(())
    }

    fn name(&self) -> &'static str {
        match self {
            BodySpec::Circle { .. } => "circle",
            BodySpec::Sphere { .. } => "sphere",
        }
    }

    /// The body in `D` dimensions.
    pub fn body<const D: usize>(&self) -> Body<D> {
        let (BodySpec::Circle { centre, radius, condition } | BodySpec::Sphere { centre, radius, condition }) = self;
        Body {
            shape: Shape::Ball { centre: Vector::<D>::from_iterator(centre.iter().copied()), radius: *radius },
            condition: *condition,
        }
    }
}

/// The geometry of a body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape<const D: usize> {
    /// A disc in 2D (the cross-section of an infinitely long cylinder), a ball in 3D.
    Ball {
        /// Centre [m].
        centre: Vector<D>,
        /// Radius [m].
        radius: f64,
    },
}

impl<const D: usize> Shape<D> {
    /// Signed distance to the surface `φ(x)` [m], positive outside the body (in the fluid).
    #[inline]
    pub fn signed_distance(&self, x: &Vector<D>) -> f64 {
        match self {
            Shape::Ball { centre, radius } => (x - centre).norm() - radius,
        }
    }

    /// Outward unit normal of the surface point closest to `x`. At the centre of a ball,
    /// where every direction is closest, the first axis.
    #[inline]
    pub fn normal(&self, x: &Vector<D>) -> Vector<D> {
        match self {
            Shape::Ball { centre, .. } => {
                let r = x - centre;
                let length = r.norm();
                if length > 0.0 {
                    r / length
                } else {
                    let mut e = Vector::<D>::zeros();
                    e[0] = 1.0;
                    e
                }
            }
        }
    }

    /// The mirror image `x − 2 φ(x) n(x)` of `x` across the surface [m].
    #[inline]
    pub fn mirror(&self, x: &Vector<D>) -> Vector<D> {
        x - self.normal(x) * (2.0 * self.signed_distance(x))
    }

    /// `J = |det ∂x_g/∂x|`, the ratio of a ghost's volume to its source's (dimensionless).
    /// For a ball, `((R − φ)/(R + φ))^{D−1}`; zero where the image reaches the centre.
    #[inline]
    pub fn mirror_jacobian(&self, x: &Vector<D>) -> f64 {
        match self {
            Shape::Ball { radius, .. } => {
                let phi = self.signed_distance(x);
                ((radius - phi) / (radius + phi)).max(0.0).powi(D as i32 - 1)
            }
        }
    }

    /// The largest ghost layer the mirror is one-to-one for [m]: a ball's radius (beyond it
    /// the image passes the centre).
    pub fn max_layer(&self) -> f64 {
        match self {
            Shape::Ball { radius, .. } => *radius,
        }
    }

    /// A length for force coefficients [m]: a ball's diameter.
    pub fn diameter(&self) -> f64 {
        match self {
            Shape::Ball { radius, .. } => 2.0 * radius,
        }
    }

    /// Points on `layers` layers parallel to the surface, at distances `(k + ½) Δx` for
    /// `k = 0 … layers − 1`, spaced about `Δx` along each layer: the body-fitted start
    /// of the fluid next to the body. A lattice cut by the surface leaves gaps between the
    /// first particles and the surface that vary from 0 to Δx around it, and with them the
    /// kernel sums across the surface: a cylinder of R = 10 Δx cut from a lattice off its
    /// symmetry points feels a net force of a third of p D in fluid at uniform pressure p
    /// (measured: 3346 N/m at p = 10⁴ Pa, D = 1 m, Δx = 0.05 m, centre (2.013, 1.968)); on
    /// fitted layers the gap is ½ Δx everywhere and that force is 10⁻¹¹ N/m
    /// (`tests/bodies.rs`). In 2D the layers
    /// are circles of `round(2π r/Δx)` points, alternate ones staggered by half a spacing; in
    /// 3D spherical Fibonacci lattices of `round(4π r²/Δx²)` points.
    pub fn fitted_layers(&self, dx: f64, layers: usize) -> Vec<Vector<D>> {
        let Shape::Ball { centre, radius } = self;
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
        }
    }
}

/// A fixed body and its wall condition.
#[derive(Debug, Clone, Copy, PartialEq)]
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

/// The force the fluid exerts on one body [N, per unit depth in 2D], split as the paper's
/// momentum equation is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Load<const D: usize> {
    /// From the pressure gradient (eq 8).
    pub pressure: Vector<D>,
    /// From the viscous term (eq 7).
    pub viscous: Vector<D>,
}

impl<const D: usize> Load<D> {
    pub fn total(&self) -> Vector<D> {
        self.pressure + self.viscous
    }
}

/// What [`loads`] needs of the fluid and its ghosts.
pub struct LoadInput<'a, const D: usize> {
    /// The operators at the positions the pressures and velocities belong to.
    pub sph: Sph<'a, D>,
    /// Mass of every particle [kg].
    pub mass: &'a [f64],
    pub pressure: &'a [f64],
    /// Fluid velocities (the first `n_fluid` entries are read) [m/s].
    pub velocity: &'a [Vector<D>],
    /// The ghosts, refreshed at the same positions (their viscous velocities and which body
    /// each is an image across).
    pub ghosts: &'a GhostWalls<D>,
    pub n_fluid: usize,
    pub rho0: f64,
    /// Kinematic viscosity ν [m²/s], if any.
    pub viscosity: Option<f64>,
    /// The background pressure `p_b` of eq 12, if declared [Pa].
    pub background_pressure: f64,
}

/// The force on each of `bodies` bodies: minus the rate of momentum the body's ghosts give the
/// fluid, pair by pair, with the scheme's own operators:
///
/// `F_p = Σ_i Σ_g (m_i/ρ0) V_g (p_i + p_g + 2 p_b) ∇W_ig` (eq 8),
/// `F_v = −Σ_i Σ_g m_i 2 ν V_g (u_i − u_g) F_ig` (eq 7, `u_g` the viscous ghost velocity),
///
/// summed over fluid particles `i` and the ghosts `g` of the body within the support. The
/// symmetric pair sum is a quadrature of `−∮ p n dS` (tests/bodies.rs) whichever pair form
/// moves the fluid: with the difference form or the tensile control
/// ([`crate::scene::PressureGradientForm`]) the fluid's pair forces are not antisymmetric, so
/// the rate of momentum the ghosts give it is not the body's load. A
/// fluid particle within the support of a body ghost is within the ghost layer of the body,
/// so it is a body ghost's source: only those are visited.
pub fn loads<const D: usize>(input: &LoadInput<'_, D>) -> Vec<Load<D>> {
    let LoadInput { sph, mass, pressure, velocity, ghosts, n_fluid, rho0, .. } = *input;
    let zero = || vec![Load { pressure: Vector::<D>::zeros(), viscous: Vector::<D>::zeros() }; ghosts.bodies().len()];
    let viscous_ghost_velocity = ghosts.viscous_velocity();
    let mut near: Vec<usize> =
        (0..ghosts.len()).filter(|&g| ghosts.body_of(g).is_some()).map(|g| ghosts.sources()[g] as usize).collect();
    near.sort_unstable();
    near.dedup();
    let nu = input.viscosity.unwrap_or(0.0);
    let background = 2.0 * input.background_pressure;
    near.into_par_iter()
        .fold(zero, |mut acc, i| {
            let (p_i, u_i) = (pressure[i] + background, velocity[i]);
            sph.for_each_neighbour(i, |j, r_ij, _, f| {
                let Some(g) = j.checked_sub(n_fluid) else { return };
                let Some(b) = ghosts.body_of(g) else { return };
                let v_j = sph.volume[j];
                let load = &mut acc[b];
                load.pressure += r_ij * (mass[i] / rho0 * v_j * (p_i + pressure[j]) * f);
                load.viscous -= (u_i - viscous_ghost_velocity[g]) * (mass[i] * 2.0 * nu * v_j * f);
            });
            acc
        })
        .reduce(zero, |mut a, b| {
            for (x, y) in a.iter_mut().zip(b) {
                x.pressure += y.pressure;
                x.viscous += y.viscous;
            }
            a
        })
}

/// The force on each body of `world` at its current state: the ghosts are refreshed from
/// the fluid (positions, velocities, pressures) and [`loads`] summed over the neighbour list.
pub fn measure<const D: usize>(world: &mut World<D>, background_pressure: Option<f64>) -> Vec<Load<D>> {
    world.update_ghosts();
    let Some(ghosts) = &world.ghosts else { return Vec::new() };
    let particles = &world.particles;
    let sph = world.sph();
    loads(&LoadInput {
        sph,
        mass: &particles.mass,
        pressure: &particles.pressure,
        velocity: &particles.velocity,
        ghosts,
        n_fluid: world.fluid_count(),
        rho0: world.rho0,
        viscosity: world.viscosity,
        background_pressure: background_pressure.unwrap_or(0.0),
    })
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
