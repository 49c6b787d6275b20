//! Closed surfaces made of flat facets: the edges of a polygon (2D) or the triangles of a
//! mesh (3D, read from STL by [`crate::geometry::stl`]), with the queries a body and a fluid
//! block need: the closest point of the surface, the signed distance and whether a point is
//! inside, and each facet's outward normal.
//!
//! The closest point is searched for in a uniform grid of cells over the surface's bounding
//! box, each holding the facets whose boxes overlap it, ring by ring of cells around the query
//! point until no unvisited cell can hold a closer point; the sign (inside or not) is that of
//! `(x − c) · n` at the closest point `c`, with `n` the normal of the feature `c` lies on: the
//! facet's own inside it, the sum of its two facets' normals on an edge, and at a vertex the sum
//! of its facets' normals weighted by their angles there (the angle-weighted pseudonormal of
//! Bærentzen & Aanæs 2005, exact for a closed, consistently oriented surface). The plain search
//! over every facet and the generalised winding number (Van Oosterom & Strackee 1983) are kept
//! beside them in the tests as their oracles.
//!
//! Written here rather than taken from parry2d/parry3d: parry 0.31 is built on glam, a second
//! linear-algebra stack beside nalgebra, and its build would add about half a minute to CI for
//! the closest point on a segment or triangle and a grid of facets.

use crate::domain::Vector;
use std::collections::HashMap;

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
    /// The outward pseudonormal of the feature it lies on (a facet's interior, an edge, a
    /// vertex), not normalised: the query point is inside when `(x − point) · pseudonormal < 0`.
    pub pseudonormal: Vector<D>,
}

/// Where on a facet its closest point lies: inside it, on an edge (3D, its two local vertex
/// indices), or at a vertex (its local index).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Feature {
    Interior,
    Edge(usize, usize),
    Vertex(usize),
}

/// A closed, consistently oriented surface of flat facets in `D` dimensions, some of which may
/// be closed off (they lie on a wall: no fluid is beyond them).
#[derive(Debug, Clone, PartialEq)]
pub struct Surface<const D: usize> {
    facets: Vec<Facet<D>>,
    /// Each facet's vertices, as indices of the surface's vertices.
    faces: Vec<[usize; D]>,
    /// The outward unit normal of each facet.
    normals: Vec<Vector<D>>,
    /// The pseudonormal of each vertex.
    vertex_normals: Vec<Vector<D>>,
    /// The pseudonormal of each edge (3D), by its vertex pair, the smaller index first.
    edge_normals: HashMap<(usize, usize), Vector<D>>,
    /// Whether fluid may lie beyond each facet (it is not on a wall).
    open: Vec<bool>,
    min: Vector<D>,
    max: Vector<D>,
    grid: FacetGrid<D>,
}

impl<const D: usize> Surface<D> {
    /// The boundary of a simple polygon (2D) with `vertices` in order, either orientation.
    pub fn polygon(vertices: &[Vector<D>]) -> Self {
        assert_eq!(D, 2, "a polygon is a 2D surface");
        let n = vertices.len();
        let faces: Vec<[usize; D]> = (0..n).map(|k| std::array::from_fn(|v| (k + v) % n)).collect();
        Self::new(vertices.to_vec(), faces)
    }

    /// The closed surface of triangles `faces` (3D) over `vertices` [m], which must be closed
    /// and consistently oriented ([`crate::geometry::stl::check_closed`]); which way it is
    /// oriented is found from the sign of the enclosed volume.
    pub fn mesh(vertices: Vec<Vector<D>>, faces: Vec<[usize; D]>) -> Self {
        assert_eq!(D, 3, "a triangle mesh is a 3D surface");
        Self::new(vertices, faces)
    }

    /// An icosphere (3D): the icosahedron's 20 faces split in four `levels` times, the new
    /// vertices pushed out onto the sphere of `radius` about `centre` [m]: `20 · 4^levels`
    /// triangles, a closed test surface of any size.
    pub fn icosphere(centre: &Vector<D>, radius: f64, levels: usize) -> Self {
        assert_eq!(D, 3, "an icosphere is a 3D surface");
        let phi = (1.0 + 5f64.sqrt()) / 2.0;
        let corners = [
            [-1.0, phi, 0.0],
            [1.0, phi, 0.0],
            [-1.0, -phi, 0.0],
            [1.0, -phi, 0.0],
            [0.0, -1.0, phi],
            [0.0, 1.0, phi],
            [0.0, -1.0, -phi],
            [0.0, 1.0, -phi],
            [phi, 0.0, -1.0],
            [phi, 0.0, 1.0],
            [-phi, 0.0, -1.0],
            [-phi, 0.0, 1.0],
        ];
        let mut unit: Vec<Vector<D>> = corners.iter().map(|c| Vector::<D>::from_fn(|a, _| c[a]).normalize()).collect();
        let mut faces: Vec<[usize; 3]> = vec![
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        for _ in 0..levels {
            let mut middle = HashMap::new();
            let mut split = |a: usize, b: usize, unit: &mut Vec<Vector<D>>| {
                *middle.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    unit.push(((unit[a] + unit[b]) * 0.5).normalize());
                    unit.len() - 1
                })
            };
            faces = faces
                .iter()
                .flat_map(|&[a, b, c]| {
                    let (ab, bc, ca) = (split(a, b, &mut unit), split(b, c, &mut unit), split(c, a, &mut unit));
                    [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
                })
                .collect();
        }
        let vertices = unit.iter().map(|u| centre + u * radius).collect();
        Self::new(vertices, faces.iter().map(|f| std::array::from_fn(|k| f[k])).collect())
    }

    fn new(vertices: Vec<Vector<D>>, mut faces: Vec<[usize; D]>) -> Self {
        let facet_of = |f: &[usize; D]| -> Facet<D> { f.map(|v| vertices[v]) };
        // Turned outward: the enclosed volume by the divergence theorem, with each facet's
        // right-hand normal, is positive.
        let signed: f64 = faces.iter().map(|f| facet_of(f)[0].dot(&area_normal(&facet_of(f)))).sum();
        if signed < 0.0 {
            faces.iter_mut().for_each(|f| f.swap(0, 1));
        }
        let facets: Vec<Facet<D>> = faces.iter().map(facet_of).collect();
        let normals: Vec<Vector<D>> = facets
            .iter()
            .map(|f| {
                let n = area_normal(f);
                let length = n.norm();
                if length > 0.0 {
                    n / length
                } else {
                    n
                }
            })
            .collect();
        let mut vertex_normals = vec![Vector::<D>::zeros(); vertices.len()];
        let mut edge_normals = HashMap::new();
        for (f, (face, n)) in facets.iter().zip(faces.iter().zip(&normals)) {
            for (k, &v) in face.iter().enumerate() {
                // 2D: each edge's normal counts once at both its ends; 3D: by the angle there.
                let weight = if D == 2 {
                    1.0
                } else {
                    let s: &[Vector<D>] = f;
                    let (u, w) = (s[(k + 1) % 3] - s[k], s[(k + 2) % 3] - s[k]);
                    (u.dot(&w) / (u.norm() * w.norm())).clamp(-1.0, 1.0).acos()
                };
                vertex_normals[v] += n * weight;
                if D == 3 {
                    let w = face[(k + 1) % D];
                    *edge_normals.entry((v.min(w), v.max(w))).or_insert_with(Vector::<D>::zeros) += n;
                }
            }
        }
        let first = vertices.first().copied().unwrap_or_else(Vector::<D>::zeros);
        let (min, max) = vertices.iter().fold((first, first), |(lo, hi), v| (lo.inf(v), hi.sup(v)));
        let grid = FacetGrid::new(&facets, &min, &max);
        let open = vec![true; facets.len()];
        Self { facets, faces, normals, vertex_normals, edge_normals, open, min, max, grid }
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
        self.facets.iter().map(|f| f[0].dot(&area_normal(f))).sum::<f64>() / D as f64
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

    /// Whether `x` is inside the solid the surface encloses (a point on the surface is not).
    pub fn contains(&self, x: &Vector<D>) -> bool {
        if (0..D).any(|a| x[a] < self.min[a] || x[a] > self.max[a]) {
            return false;
        }
        self.closest(x, false).is_some_and(|c| (x - c.point).dot(&c.pseudonormal) < 0.0)
    }

    /// The closest point to `x` of the open facets (`open_only`) or of all of them; `None`
    /// when there is none.
    pub fn closest(&self, x: &Vector<D>, open_only: bool) -> Option<Closest<D>> {
        let mut best: Option<(f64, usize, Vector<D>, Feature)> = None;
        self.grid.search(x, |k| {
            if open_only && !self.open[k] {
                return best.map(|b| b.0.sqrt());
            }
            let (point, feature) = closest_on_facet(&self.facets[k], x);
            let distance_sq = (x - point).norm_squared();
            if best.is_none_or(|b| distance_sq < b.0) {
                best = Some((distance_sq, k, point, feature));
            }
            best.map(|b| b.0.sqrt())
        });
        best.map(|(distance_sq, facet, point, feature)| Closest {
            point,
            distance: distance_sq.sqrt(),
            facet,
            pseudonormal: self.pseudonormal(facet, feature),
        })
    }

    /// The outward pseudonormal of `feature` of facet `k`.
    fn pseudonormal(&self, k: usize, feature: Feature) -> Vector<D> {
        let face = &self.faces[k];
        match feature {
            Feature::Interior => self.normals[k],
            Feature::Vertex(v) => self.vertex_normals[face[v]],
            Feature::Edge(a, b) => {
                let (v, w) = (face[a], face[b]);
                self.edge_normals.get(&(v.min(w), v.max(w))).copied().unwrap_or(self.normals[k])
            }
        }
    }
}

/// The right-hand normal of facet `f` scaled by its measure (length in 2D, area in 3D): for a
/// segment `a → b`, `(b − a)` turned clockwise; for a triangle, `(b − a) × (c − a) / 2`.
fn area_normal<const D: usize>(f: &Facet<D>) -> Vector<D> {
    let s: &[Vector<D>] = f;
    let u = s[1] - s[0];
    if D == 2 {
        return Vector::<D>::from_fn(|a, _| if a == 0 { u[1] } else { -u[0] });
    }
    let v = s[2] - s[0];
    Vector::<D>::from_fn(|a, _| {
        let (i, j) = ((a + 1) % 3, (a + 2) % 3);
        0.5 * (u[i] * v[j] - u[j] * v[i])
    })
}

/// The point of facet `f` (a segment in 2D, a triangle in 3D) closest to `x` [m], and the
/// feature it lies on.
fn closest_on_facet<const D: usize>(f: &Facet<D>, x: &Vector<D>) -> (Vector<D>, Feature) {
    let s: &[Vector<D>] = f;
    if D == 2 {
        let (a, b) = (s[0], s[1]);
        let ab = b - a;
        let t = (x - a).dot(&ab) / ab.norm_squared();
        return if t <= 0.0 {
            (a, Feature::Vertex(0))
        } else if t >= 1.0 {
            (b, Feature::Vertex(1))
        } else {
            (a + ab * t, Feature::Interior)
        };
    }
    // Ericson, Real-Time Collision Detection (2005), section 5.1.5: the Voronoi region of the
    // triangle's vertices, edges and face that holds x.
    let (a, b, c) = (s[0], s[1], s[2]);
    let (ab, ac, ap) = (b - a, c - a, x - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Feature::Vertex(0));
    }
    let bp = x - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (a + ab * (d1 / (d1 - d3)), Feature::Edge(0, 1));
    }
    let cp = x - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (a + ac * (d2 / (d2 - d6)), Feature::Edge(0, 2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))), Feature::Edge(1, 2));
    }
    let denominator = 1.0 / (va + vb + vc);
    (a + ab * (vb * denominator) + ac * (vc * denominator), Feature::Interior)
}

/// A uniform grid of cells over a surface's bounding box, each listing the facets whose boxes
/// overlap it (about two cells per facet).
#[derive(Debug, Clone, PartialEq)]
struct FacetGrid<const D: usize> {
    origin: Vector<D>,
    cell: f64,
    counts: [usize; D],
    /// Cell `c`'s facets are `members[starts[c]..starts[c + 1]]`.
    starts: Vec<usize>,
    members: Vec<usize>,
}

impl<const D: usize> FacetGrid<D> {
    fn new(facets: &[Facet<D>], min: &Vector<D>, max: &Vector<D>) -> Self {
        let extent = max - min;
        let diagonal = extent.norm().max(f64::MIN_POSITIVE);
        let cells_wanted = (2 * facets.len()).max(1) as f64;
        let volume: f64 = extent.iter().map(|e| e.max(1e-9 * diagonal)).product();
        let cell = (volume / cells_wanted).powf(1.0 / D as f64).max(1e-9 * diagonal);
        let counts: [usize; D] = std::array::from_fn(|a| ((extent[a] / cell).ceil() as usize).max(1));
        let mut grid = Self { origin: *min, cell, counts, starts: Vec::new(), members: Vec::new() };
        let total: usize = counts.iter().product();
        let mut lists = vec![Vec::new(); total];
        for (k, f) in facets.iter().enumerate() {
            let lo = f.iter().fold(f[0], |lo, v| lo.inf(v));
            let hi = f.iter().fold(f[0], |hi, v| hi.sup(v));
            let (from, to) = (grid.cell_of(&lo), grid.cell_of(&hi));
            grid.for_each_in(&from, &to, |index| lists[grid.linear(index)].push(k));
        }
        grid.starts.push(0);
        for list in &lists {
            grid.members.extend_from_slice(list);
            grid.starts.push(grid.members.len());
        }
        grid
    }

    /// The cell index along each axis of `x`, clamped to the grid.
    fn cell_of(&self, x: &Vector<D>) -> [usize; D] {
        std::array::from_fn(|a| {
            (((x[a] - self.origin[a]) / self.cell).floor().max(0.0) as usize).min(self.counts[a] - 1)
        })
    }

    fn linear(&self, index: &[usize; D]) -> usize {
        (0..D).fold(0, |linear, a| linear * self.counts[a] + index[a])
    }

    /// Calls `visit` with the index of every cell from `from` to `to` (inclusive).
    fn for_each_in(&self, from: &[usize; D], to: &[usize; D], mut visit: impl FnMut(&[usize; D])) {
        let mut index = *from;
        loop {
            visit(&index);
            let mut a = D;
            loop {
                if a == 0 {
                    return;
                }
                a -= 1;
                if index[a] < to[a] {
                    index[a] += 1;
                    break;
                }
                index[a] = from[a];
            }
        }
    }

    /// Offers every facet to `offer` ring by ring of cells around `x` (clamped to the grid),
    /// until the distance `offer` returns for the best so far is no larger than any point of
    /// the next ring can be. A point outside the grid is no closer to a facet inside it than
    /// its projection onto the grid is, so the rings are counted from that projection's cell.
    fn search(&self, x: &Vector<D>, mut offer: impl FnMut(usize) -> Option<f64>) {
        let centre = self.cell_of(x);
        let widest = self.counts.iter().copied().max().unwrap_or(1);
        let mut best: Option<f64> = None;
        for ring in 0..=widest {
            let from: [usize; D] = std::array::from_fn(|a| centre[a].saturating_sub(ring));
            let to: [usize; D] = std::array::from_fn(|a| (centre[a] + ring).min(self.counts[a] - 1));
            self.for_each_in(&from, &to, |index| {
                if (0..D).any(|a| index[a].abs_diff(centre[a]) == ring) {
                    let c = self.linear(index);
                    for &k in &self.members[self.starts[c]..self.starts[c + 1]] {
                        best = offer(k);
                    }
                }
            });
            // Every point of a cell `ring + 1` cells away is at least `ring` cells away.
            if best.is_some_and(|d| d <= ring as f64 * self.cell) {
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector2, Vector3};
    use rand::{Rng, SeedableRng};

    /// The cube `[lo, hi]³`: its 8 corners and 12 triangles, outward by the right-hand rule
    /// unless `flip`.
    fn cube(lo: f64, hi: f64, flip: bool) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
        let corners = (0..8).map(|i| Vector3::from_fn(|a, _| if (i >> a) & 1 == 1 { hi } else { lo })).collect();
        // Each face as a quad of corner indices, counter-clockwise seen from outside.
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let faces = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .map(|t| if flip { [t[0], t[2], t[1]] } else { t })
            .collect();
        (corners, faces)
    }

    /// The oracle of [`Surface::closest`]: every facet tried.
    fn closest_by_every_facet<const D: usize>(surface: &Surface<D>, x: &Vector<D>, open_only: bool) -> Option<f64> {
        (0..surface.facets.len())
            .filter(|&k| !open_only || surface.open[k])
            .map(|k| (x - closest_on_facet(&surface.facets[k], x).0).norm())
            .min_by(f64::total_cmp)
    }

    /// The oracle of [`Surface::contains`] in 3D: the generalised winding number of the
    /// triangles about `x` (1 inside a closed surface, 0 outside), from the solid angle each
    /// subtends.
    fn winding_number(surface: &Surface<3>, x: &Vector3<f64>) -> f64 {
        let total: f64 = surface
            .facets
            .iter()
            .map(|f| {
                let (a, b, c) = (f[0] - x, f[1] - x, f[2] - x);
                let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
                let denominator = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
                2.0 * a.dot(&b.cross(&c)).atan2(denominator)
            })
            .sum();
        total / (4.0 * std::f64::consts::PI)
    }

    #[test]
    fn a_cube_of_triangles_holds_its_inside_either_way_round() {
        for flip in [false, true] {
            let (vertices, faces) = cube(0.0, 1.0, flip);
            let surface = Surface::mesh(vertices, faces);
            let points = crate::lattice::regular(&Vector3::repeat(-0.3), &Vector3::repeat(1.3), 0.1);
            for x in &points {
                let exact = x.iter().all(|&c| (0.0..1.0).contains(&c));
                assert_eq!(surface.contains(x), exact, "{x:?}, flipped {flip}");
            }
            assert!((surface.volume() - 1.0).abs() < 1e-15);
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
    fn the_grid_search_and_the_sign_agree_with_every_facet_and_the_winding_number() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let sphere = Surface::icosphere(&Vector3::zeros(), 1.0, 3);
        assert_eq!(sphere.facets().len(), 1280);
        let (vertices, faces) = cube(-0.5, 0.5, false);
        let cube = Surface::mesh(vertices, faces).closing(|f| f.iter().all(|v| v[2] == -0.5));
        for surface in [&sphere, &cube] {
            for _ in 0..4000 {
                let x = Vector3::from_fn(|_, _| rng.random_range(-1.6..1.6));
                for open_only in [false, true] {
                    let fast = surface.closest(&x, open_only).map(|c| c.distance);
                    let every = closest_by_every_facet(surface, &x, open_only);
                    let agree = match (fast, every) {
                        (Some(a), Some(b)) => (a - b).abs() <= 1e-12,
                        _ => false,
                    };
                    assert!(agree, "at {x:?} (open only {open_only}): grid {fast:?}, every facet {every:?}");
                }
                let winding = winding_number(surface, &x);
                assert!((winding - winding.round()).abs() < 1e-9, "winding number {winding} at {x:?}");
                assert_eq!(surface.contains(&x), winding.round() == 1.0, "at {x:?}: winding number {winding}");
            }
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
            // Off the notch's corner, outside, and inside the concave corner.
            assert!(!surface.contains(&Vector2::new(0.6, 0.6)) && surface.contains(&Vector2::new(0.45, 0.45)));
            assert!((surface.volume() - 0.75).abs() < 1e-15);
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
