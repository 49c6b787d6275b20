//! Solids a fluid block is made of: boxes, discs and spheres, cylinders, polygons, and the
//! difference of one solid and others (fluid with a hole, a tank with an inner wall).
//!
//! A solid answers one question, whether a point is inside it ([`Solid::contains`]), and gives
//! the box that bounds it; the fluid is the lattice points of that box inside the solid
//! (`setup`). The point-in-polygon test and the distance to a segment are a few lines each, so
//! they are written here rather than taken from a geometry crate (parry2d/parry3d would bring a
//! second linear-algebra stack for them).
//!
//! Every solid is half-open in the same way as the box `[min, max)`: a point on the surface may
//! fall on either side, and a lattice is never aligned with a curved surface, so the choice only
//! matters for boxes, whose lower faces are inside and upper faces outside.

use crate::domain::Vector;

pub mod stl;
pub mod surface;

/// A solid in `D` dimensions [m].
#[derive(Debug, Clone, PartialEq)]
pub enum Solid<const D: usize> {
    /// The axis-aligned box `[min, max)`.
    Box { min: Vector<D>, max: Vector<D> },
    /// The ball `|x − centre| < radius`: a disc in 2D, a sphere in 3D.
    Ball { centre: Vector<D>, radius: f64 },
    /// The points within `radius` of the segment `from`–`to` whose projection falls on it: a
    /// circular cylinder with flat ends (3D).
    Cylinder { from: Vector<D>, to: Vector<D>, radius: f64 },
    /// A simple polygon (2D), its vertices in order (either orientation), closed implicitly.
    Polygon { vertices: Vec<Vector<D>> },
    /// `of` without any of `minus`.
    Difference { of: Box<Solid<D>>, minus: Vec<Solid<D>> },
    /// The inside of a closed surface (a triangle mesh from STL in 3D).
    Surface(std::sync::Arc<surface::Surface<D>>),
}

impl<const D: usize> Solid<D> {
    /// Whether `x` is inside.
    pub fn contains(&self, x: &Vector<D>) -> bool {
        match self {
            Solid::Box { min, max } => (0..D).all(|a| x[a] >= min[a] && x[a] < max[a]),
            Solid::Ball { centre, radius } => (x - centre).norm_squared() < radius * radius,
            Solid::Cylinder { from, to, radius } => {
                let axis = to - from;
                let along = (x - from).dot(&axis) / axis.norm_squared();
                (0.0..1.0).contains(&along) && (x - from - axis * along).norm_squared() < radius * radius
            }
            Solid::Polygon { vertices } => polygon_contains(vertices, x),
            Solid::Difference { of, minus } => of.contains(x) && !minus.iter().any(|m| m.contains(x)),
            Solid::Surface(surface) => surface.contains(x),
        }
    }

    /// The smallest axis-aligned box `(min, max)` that holds the solid [m].
    pub fn bounds(&self) -> (Vector<D>, Vector<D>) {
        match self {
            Solid::Box { min, max } => (*min, *max),
            Solid::Ball { centre, radius } => (centre.add_scalar(-radius), centre.add_scalar(*radius)),
            Solid::Cylinder { from, to, radius } => {
                // Each axis: the ends' extent plus the radius times the sine of the angle
                // between that axis and the cylinder's (the discs at the ends).
                let axis = (to - from).normalize();
                let reach = Vector::<D>::from_fn(|a, _| radius * (1.0 - axis[a] * axis[a]).max(0.0).sqrt());
                (from.inf(to) - reach, from.sup(to) + reach)
            }
            Solid::Polygon { vertices } => {
                let first = vertices.first().copied().unwrap_or_else(Vector::<D>::zeros);
                vertices.iter().fold((first, first), |(lo, hi), v| (lo.inf(v), hi.sup(v)))
            }
            Solid::Difference { of, .. } => of.bounds(),
            Solid::Surface(surface) => surface.bounds(),
        }
    }

    /// The volume (area in 2D) [m^D]: exact for the primitives; for a difference, `of`'s less
    /// the parts of `minus` inside it, which is exact when each of `minus` lies inside `of` and
    /// they do not overlap, and an under-estimate otherwise.
    pub fn volume(&self) -> f64 {
        match self {
            Solid::Box { min, max } => (max - min).iter().map(|l| l.max(0.0)).product(),
            Solid::Ball { radius, .. } => match D {
                1 => 2.0 * radius,
                2 => std::f64::consts::PI * radius * radius,
                _ => 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
            },
            Solid::Cylinder { from, to, radius } => std::f64::consts::PI * radius * radius * (to - from).norm(),
            Solid::Polygon { vertices } => polygon_area(vertices).abs(),
            Solid::Difference { of, minus } => (of.volume() - minus.iter().map(Solid::volume).sum::<f64>()).max(0.0),
            Solid::Surface(surface) => surface.volume(),
        }
    }
}

/// The signed area of a polygon (positive counter-clockwise) by the shoelace formula [m²].
pub fn polygon_area<const D: usize>(vertices: &[Vector<D>]) -> f64 {
    let n = vertices.len();
    0.5 * (0..n)
        .map(|k| {
            let (a, b) = (&vertices[k], &vertices[(k + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
}

/// Even–odd rule: a ray from `x` along +x crosses the boundary an odd number of times.
fn polygon_contains<const D: usize>(vertices: &[Vector<D>], x: &Vector<D>) -> bool {
    let n = vertices.len();
    let mut inside = false;
    for k in 0..n {
        let (a, b) = (&vertices[k], &vertices[(k + 1) % n]);
        // The edge straddles the ray's height (half-open, so a vertex is counted once).
        if (a[1] > x[1]) != (b[1] > x[1]) {
            let crossing = a[0] + (x[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if x[0] < crossing {
                inside = !inside;
            }
        }
    }
    inside
}

/// The first pair of edges `(k, l)` of a polygon that cross or touch (other than neighbours at
/// their shared vertex), if any: a polygon without one is simple.
pub fn polygon_self_intersection<const D: usize>(vertices: &[Vector<D>]) -> Option<(usize, usize)> {
    let n = vertices.len();
    let cross =
        |o: &Vector<D>, a: &Vector<D>, b: &Vector<D>| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let on_segment = |p: &Vector<D>, a: &Vector<D>, b: &Vector<D>| {
        p[0] >= a[0].min(b[0]) && p[0] <= a[0].max(b[0]) && p[1] >= a[1].min(b[1]) && p[1] <= a[1].max(b[1])
    };
    let meet = |p1: &Vector<D>, p2: &Vector<D>, q1: &Vector<D>, q2: &Vector<D>| {
        let (d1, d2) = (cross(q1, q2, p1), cross(q1, q2, p2));
        let (d3, d4) = (cross(p1, p2, q1), cross(p1, p2, q2));
        if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
            return true;
        }
        (d1 == 0.0 && on_segment(p1, q1, q2))
            || (d2 == 0.0 && on_segment(p2, q1, q2))
            || (d3 == 0.0 && on_segment(q1, p1, p2))
            || (d4 == 0.0 && on_segment(q2, p1, p2))
    };
    for k in 0..n {
        for l in k + 1..n {
            let neighbours = l == k + 1 || (k == 0 && l == n - 1);
            if neighbours {
                continue;
            }
            let (p1, p2) = (&vertices[k], &vertices[(k + 1) % n]);
            let (q1, q2) = (&vertices[l], &vertices[(l + 1) % n]);
            if meet(p1, p2, q1, q2) {
                return Some((k, l));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice;
    use nalgebra::{Vector2, Vector3};

    /// The points of a regular lattice over `[lo, hi]^D` inside `solid`, against `exact`.
    fn agrees_on_a_lattice<const D: usize>(solid: &Solid<D>, lo: f64, hi: f64, exact: impl Fn(&Vector<D>) -> bool) {
        let points = lattice::regular(&Vector::<D>::repeat(lo), &Vector::<D>::repeat(hi), (hi - lo) / 40.0);
        let mut inside = 0;
        for x in &points {
            assert_eq!(solid.contains(x), exact(x), "{solid:?} at {x:?}");
            inside += usize::from(exact(x));
        }
        assert!(inside > 0 && inside < points.len(), "the lattice straddles the surface");
    }

    #[test]
    fn each_primitive_and_the_difference_against_the_exact_set() {
        let ball = Solid::Ball { centre: Vector2::new(0.1, -0.2), radius: 0.6 };
        agrees_on_a_lattice(&ball, -1.0, 1.0, |x| (x[0] - 0.1).powi(2) + (x[1] + 0.2).powi(2) < 0.36);
        let sphere = Solid::Ball { centre: Vector3::new(0.0, 0.1, 0.0), radius: 0.7 };
        agrees_on_a_lattice(&sphere, -1.0, 1.0, |x| x[0].powi(2) + (x[1] - 0.1).powi(2) + x[2].powi(2) < 0.49);
        let cylinder =
            Solid::Cylinder { from: Vector3::new(-0.5, 0.0, 0.0), to: Vector3::new(0.5, 0.0, 0.0), radius: 0.4 };
        agrees_on_a_lattice(&cylinder, -1.0, 1.0, |x| x[0] >= -0.5 && x[0] < 0.5 && x[1].powi(2) + x[2].powi(2) < 0.16);
        // An L: the unit square less its upper-right quarter, clockwise.
        let l_shape = Solid::Polygon {
            vertices: [(0.0, 0.0), (0.0, 1.0), (0.5, 1.0), (0.5, 0.5), (1.0, 0.5), (1.0, 0.0)]
                .iter()
                .map(|&(x, y)| Vector2::new(x, y))
                .collect(),
        };
        let in_l = |x: &Vector2<f64>| {
            let in_square = (0.0..1.0).contains(&x[0]) && (0.0..1.0).contains(&x[1]);
            in_square && !(x[0] > 0.5 && x[1] > 0.5)
        };
        agrees_on_a_lattice(&l_shape, -0.2, 1.2, in_l);
        let holed = Solid::Difference {
            of: Box::new(Solid::Box { min: Vector2::new(-1.0, -1.0), max: Vector2::new(1.0, 1.0) }),
            minus: vec![Solid::Ball { centre: Vector2::zeros(), radius: 0.5 }],
        };
        agrees_on_a_lattice(&holed, -1.5, 1.5, |x| x.amax() < 1.0 && x[0] >= -1.0 && x[1] >= -1.0 && x.norm() >= 0.5);
    }

    #[test]
    fn volumes_and_bounds() {
        let ball = Solid::Ball { centre: Vector2::new(1.0, 2.0), radius: 0.5 };
        assert!((ball.volume() - std::f64::consts::PI * 0.25).abs() < 1e-15);
        assert_eq!(ball.bounds(), (Vector2::new(0.5, 1.5), Vector2::new(1.5, 2.5)));
        let tilted = Solid::Cylinder { from: Vector3::zeros(), to: Vector3::new(1.0, 1.0, 0.0), radius: 0.1 };
        let (lo, hi) = tilted.bounds();
        let s = 0.1 * 0.5f64.sqrt();
        assert!(
            (lo - Vector3::new(-s, -s, -0.1)).norm() < 1e-15
                && (hi - Vector3::new(1.0 + s, 1.0 + s, 0.1)).norm() < 1e-15
        );
        let square: Vec<_> =
            [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)].iter().map(|&(x, y)| Vector2::new(x, y)).collect();
        assert_eq!(polygon_area(&square), 2.0);
        let clockwise: Vec<_> = square.iter().rev().copied().collect();
        assert_eq!(Solid::Polygon { vertices: clockwise }.volume(), 2.0);
    }

    #[test]
    fn a_bow_tie_is_not_simple_and_an_l_is() {
        let bow_tie: Vec<_> =
            [(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)].iter().map(|&(x, y)| Vector2::new(x, y)).collect();
        assert_eq!(polygon_self_intersection(&bow_tie), Some((0, 2)));
        let l_shape: Vec<_> = [(0.0, 0.0), (0.0, 1.0), (0.5, 1.0), (0.5, 0.5), (1.0, 0.5), (1.0, 0.0)]
            .iter()
            .map(|&(x, y)| Vector2::new(x, y))
            .collect();
        assert_eq!(polygon_self_intersection(&l_shape), None);
    }
}
