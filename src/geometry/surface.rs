//! Closed surfaces made of flat facets: the edges of a polygon (2D) or the triangles of a
//! mesh (3D, read from STL by [`crate::geometry::stl`]), with the three queries a body and a
//! fluid block need: whether a point is inside, the closest point of the surface, and each
//! facet's outward normal.
//!
//! Inside is the even–odd rule along +x in 2D and the generalised winding number in 3D (the
//! sum of the solid angles the triangles subtend at the point, Van Oosterom & Strackee 1983:
//! 4π inside a closed surface, 0 outside), which needs no ray and no tolerance at edges.
//! The closest point is found over every facet; the queries run once per lattice point at
//! set-up and, per step, only for particles inside the bounding box.
//!
//! Written here rather than taken from parry2d/parry3d: parry 0.31 is built on glam, a second
//! linear-algebra stack beside nalgebra, and its build would add about half a minute to CI for
//! the two functions (closest point on a segment or triangle, winding number) used here.

use crate::domain::Vector;

/// A facet: a segment `[a, b]` in 2D, a triangle `[a, b, c]` in 3D [m].
pub type Facet<const D: usize> = [Vector<D>; D];

/// The closest point of a surface to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest<const D: usize> {
    /// The point of the surface [m].
    pub point: Vector<D>,
    /// Its distance from the query point [m].
    pub distance: f64,
    /// The facet it lies on.
    pub facet: usize,
}

/// A closed, consistently oriented surface of flat facets in `D` dimensions, some of which may
/// be closed off (they lie on a wall: no fluid is beyond them).
#[derive(Debug, Clone, PartialEq)]
pub struct Surface<const D: usize> {
    facets: Vec<Facet<D>>,
    /// The outward unit normal of each facet.
    normals: Vec<Vector<D>>,
    /// Whether fluid may lie beyond each facet (it is not on a wall).
    open: Vec<bool>,
    min: Vector<D>,
    max: Vector<D>,
}

impl<const D: usize> Surface<D> {
    /// The boundary of a simple polygon (2D) with `vertices` in order, either orientation.
    pub fn polygon(vertices: &[Vector<D>]) -> Self {
        assert_eq!(D, 2, "a polygon is a 2D surface");
        let n = vertices.len();
        let counter_clockwise = super::polygon_area(vertices) > 0.0;
        let facets: Vec<Facet<D>> = (0..n)
            .map(|k| {
                let (a, b) = (vertices[k], vertices[(k + 1) % n]);
                std::array::from_fn(|v| if v == 0 { a } else { b })
            })
            .collect();
        let normals = facets
            .iter()
            .map(|f| {
                let edge = f[1] - f[0];
                // Counter-clockwise, the solid is on the left of each edge: outward is its right.
                let right = Vector::<D>::from_fn(|a, _| if a == 0 { edge[1] } else { -edge[0] });
                let outward = if counter_clockwise { right } else { -right };
                outward / outward.norm()
            })
            .collect();
        Self::from_parts(facets, normals)
    }

    /// The surface of triangles `triangles` (3D), which must be closed and consistently
    /// oriented ([`crate::geometry::stl::check_closed`]); the orientation (outward or inward
    /// normals by the right-hand rule) is found from the sign of the enclosed volume.
    pub fn triangles(triangles: Vec<Facet<D>>) -> Self {
        assert_eq!(D, 3, "a triangle mesh is a 3D surface");
        let cross = |u: &Vector<D>, v: &Vector<D>| {
            Vector::<D>::from_fn(|a, _| {
                let (i, j) = ((a + 1) % 3, (a + 2) % 3);
                u[i] * v[j] - u[j] * v[i]
            })
        };
        let corners = |f: &Facet<D>| {
            let s: &[Vector<D>] = f;
            (s[0], s[1], s[2])
        };
        let volume: f64 = triangles
            .iter()
            .map(|f| {
                let (a, b, c) = corners(f);
                a.dot(&cross(&b, &c))
            })
            .sum();
        let sign = if volume < 0.0 { -1.0 } else { 1.0 };
        let normals = triangles
            .iter()
            .map(|f| {
                let (a, b, c) = corners(f);
                let n = cross(&(b - a), &(c - a)) * sign;
                let length = n.norm();
                if length > 0.0 {
                    n / length
                } else {
                    n
                }
            })
            .collect();
        Self::from_parts(triangles, normals)
    }

    fn from_parts(facets: Vec<Facet<D>>, normals: Vec<Vector<D>>) -> Self {
        let first = facets.first().map_or_else(Vector::<D>::zeros, |f| f[0]);
        let (min, max) = facets.iter().flatten().fold((first, first), |(lo, hi), v| (lo.inf(v), hi.sup(v)));
        let open = vec![true; facets.len()];
        Self { facets, normals, open, min, max }
    }

    /// The same surface with the facets for which `on_wall` holds closed off.
    pub fn closing(mut self, on_wall: impl Fn(&Facet<D>) -> bool) -> Self {
        for (open, facet) in self.open.iter_mut().zip(&self.facets) {
            *open = !on_wall(facet);
        }
        self
    }

    pub fn facets(&self) -> &[Facet<D>] {
        &self.facets
    }

    /// The outward unit normal of facet `k`.
    pub fn normal(&self, k: usize) -> Vector<D> {
        self.normals[k]
    }

    /// Whether facet `k` is open (fluid may lie beyond it).
    pub fn is_open(&self, k: usize) -> bool {
        self.open[k]
    }

    /// The volume enclosed (area in 2D) [m^D]: the divergence theorem over the facets,
    /// `Σ (a · n) |facet| / D`.
    pub fn volume(&self) -> f64 {
        let measure = |f: &Facet<D>| {
            let s: &[Vector<D>] = f;
            if D == 2 {
                (s[1] - s[0]).norm()
            } else {
                let (u, v) = (s[1] - s[0], s[2] - s[0]);
                let cross = Vector::<D>::from_fn(|a, _| {
                    let (i, j) = ((a + 1) % 3, (a + 2) % 3);
                    u[i] * v[j] - u[j] * v[i]
                });
                0.5 * cross.norm()
            }
        };
        self.facets.iter().zip(&self.normals).map(|(f, n)| f[0].dot(n) * measure(f)).sum::<f64>() / D as f64
    }

    /// The smallest axis-aligned box `(min, max)` holding the surface [m].
    pub fn bounds(&self) -> (Vector<D>, Vector<D>) {
        (self.min, self.max)
    }

    /// The distance from `x` to the bounding box (zero inside it) [m]: a lower bound of the
    /// distance to the surface for a point outside the box.
    pub fn distance_to_bounds(&self, x: &Vector<D>) -> f64 {
        (x - x.zip_zip_map(&self.min, &self.max, |v, lo, hi| v.clamp(lo, hi))).norm()
    }

    /// Whether `x` is inside the solid the surface encloses.
    pub fn contains(&self, x: &Vector<D>) -> bool {
        if (0..D).any(|a| x[a] < self.min[a] || x[a] > self.max[a]) {
            return false;
        }
        match D {
            2 => {
                let mut inside = false;
                for f in &self.facets {
                    let (a, b) = (&f[0], &f[1]);
                    // The edge straddles the ray's height (half-open: a vertex counts once).
                    if (a[1] > x[1]) != (b[1] > x[1]) && x[0] < a[0] + (x[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]) {
                        inside = !inside;
                    }
                }
                inside
            }
            _ => self.winding_number(x).abs() > 0.5,
        }
    }

    /// The generalised winding number of the triangles about `x` (3D): 1 inside a closed
    /// surface, 0 outside (−1 inside one oriented inwards).
    fn winding_number(&self, x: &Vector<D>) -> f64 {
        let total: f64 = self
            .facets
            .iter()
            .map(|f| {
                let s: &[Vector<D>] = f;
                let (a, b, c) = (s[0] - x, s[1] - x, s[2] - x);
                let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
                let triple = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]);
                let denominator = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
                2.0 * triple.atan2(denominator)
            })
            .sum();
        total / (4.0 * std::f64::consts::PI)
    }

    /// The closest point to `x` of the open facets (`open_only`) or of all of them; `None`
    /// when there is none.
    pub fn closest(&self, x: &Vector<D>, open_only: bool) -> Option<Closest<D>> {
        let mut best: Option<Closest<D>> = None;
        for (k, f) in self.facets.iter().enumerate() {
            if open_only && !self.open[k] {
                continue;
            }
            let point = closest_on_facet(f, x);
            let distance = (x - point).norm();
            if best.is_none_or(|b| distance < b.distance) {
                best = Some(Closest { point, distance, facet: k });
            }
        }
        best
    }
}

/// The point of facet `f` (a segment in 2D, a triangle in 3D) closest to `x` [m].
pub fn closest_on_facet<const D: usize>(f: &Facet<D>, x: &Vector<D>) -> Vector<D> {
    let s: &[Vector<D>] = f;
    if D == 2 {
        let (a, b) = (s[0], s[1]);
        let ab = b - a;
        let t = ((x - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        return a + ab * t;
    }
    // Ericson, Real-Time Collision Detection (2005), section 5.1.5: the Voronoi region of the
    // triangle's vertices, edges and face that holds x.
    let (a, b, c) = (s[0], s[1], s[2]);
    let (ab, ac, ap) = (b - a, c - a, x - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = x - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = x - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denominator = 1.0 / (va + vb + vc);
    a + ab * (vb * denominator) + ac * (vc * denominator)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector2, Vector3};

    /// The 12 triangles of the cube `[lo, hi]³`, outward by the right-hand rule unless `flip`.
    pub(crate) fn cube(lo: f64, hi: f64, flip: bool) -> Vec<Facet<3>> {
        let corner = |i: usize| {
            Vector3::new(
                if i & 1 != 0 { hi } else { lo },
                if i & 2 != 0 { hi } else { lo },
                if i & 4 != 0 { hi } else { lo },
            )
        };
        // Each face as a quad of corner indices, counter-clockwise seen from outside.
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .map(|t| {
                let t = if flip { [t[0], t[2], t[1]] } else { t };
                t.map(corner)
            })
            .collect()
    }

    #[test]
    fn a_cube_of_triangles_holds_its_inside_either_way_round() {
        for flip in [false, true] {
            let surface = Surface::triangles(cube(0.0, 1.0, flip));
            let points = crate::lattice::regular(&Vector3::repeat(-0.3), &Vector3::repeat(1.3), 0.1);
            for x in &points {
                let exact = x.iter().all(|&c| (0.0..1.0).contains(&c));
                assert_eq!(surface.contains(x), exact, "{x:?}, flipped {flip}");
            }
            // Outward normals whichever way the triangles turn.
            let top = surface.closest(&Vector3::new(0.3, 0.4, 1.2), false).unwrap();
            assert!((top.point - Vector3::new(0.3, 0.4, 1.0)).norm() < 1e-15 && (top.distance - 0.2).abs() < 1e-15);
            assert!((surface.normal(top.facet) - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-15);
            // Off an edge and off a corner the closest point is on the edge, the corner.
            let edge = surface.closest(&Vector3::new(1.3, 0.5, 1.4), false).unwrap();
            assert!((edge.point - Vector3::new(1.0, 0.5, 1.0)).norm() < 1e-15, "{edge:?}");
            let corner = surface.closest(&Vector3::new(-0.1, -0.2, -0.3), false).unwrap();
            assert!(corner.point.norm() < 1e-15, "{corner:?}");
        }
    }

    #[test]
    fn closest_points_of_a_polygon_and_its_outward_normals() {
        let l_shape: Vec<_> = [(0.0, 0.0), (1.0, 0.0), (1.0, 0.5), (0.5, 0.5), (0.5, 1.0), (0.0, 1.0)]
            .iter()
            .map(|&(x, y)| Vector2::new(x, y))
            .collect();
        for vertices in [l_shape.clone(), l_shape.iter().rev().copied().collect()] {
            let surface = Surface::polygon(&vertices);
            assert!(surface.contains(&Vector2::new(0.25, 0.75)) && !surface.contains(&Vector2::new(0.75, 0.75)));
            // Inside, the nearest edge of the notch; its normal points out of the solid.
            let c = surface.closest(&Vector2::new(0.45, 0.7), false).unwrap();
            assert!((c.point - Vector2::new(0.5, 0.7)).norm() < 1e-15 && (c.distance - 0.05).abs() < 1e-15);
            assert!((surface.normal(c.facet) - Vector2::new(1.0, 0.0)).norm() < 1e-15);
            // The floor closed off: the nearest open facet of a point near it is another one.
            let closed = surface.clone().closing(|f| f[0][1] == 0.0 && f[1][1] == 0.0);
            let c = closed.closest(&Vector2::new(0.2, 0.05), true).unwrap();
            assert!((c.point - Vector2::new(0.0, 0.05)).norm() < 1e-15, "{c:?}");
        }
    }
}
