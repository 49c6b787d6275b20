//! Triangle meshes from STL files (binary or ASCII, read by `stl_io`), checked to bound a
//! solid: every edge shared by exactly two triangles that run along it in opposite directions
//! (watertight and consistently oriented), no triangle without area, and no triangle crossing
//! another. The surface they make is a [`Surface`] in 3D (a fluid block or a body).

use super::surface::Surface;
use crate::domain::Vector;
use std::collections::HashMap;
use std::path::Path;

/// Why a mesh cannot bound a solid.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MeshError {
    #[error("cannot read {path}: {message}")]
    Read { path: String, message: String },
    #[error("holds no triangle")]
    Empty,
    #[error("triangle {triangle} has no area")]
    Degenerate { triangle: usize },
    #[error(
        "is not watertight: the edge from vertex {from:?} to {to:?} belongs to {count} triangle(s), not 2 (first: \
         triangle {triangle})"
    )]
    Open { from: [f64; 3], to: [f64; 3], count: usize, triangle: usize },
    #[error(
        "is not consistently oriented: triangles {first} and {second} run the same way along their shared edge from \
         {from:?} to {to:?}"
    )]
    Orientation { first: usize, second: usize, from: [f64; 3], to: [f64; 3] },
    #[error("intersects itself: an edge of triangle {first} crosses triangle {second}")]
    SelfIntersecting { first: usize, second: usize },
}

/// The default scale of an STL file's vertices (a scene's `scale`): none.
pub fn unit_scale() -> f64 {
    1.0
}

/// The checked surface of the STL file at `path`, in a `D`-dimensional scene (3D only), each
/// vertex `v` placed at `scale v + offset` [m] (`offset` empty for none).
pub fn read<const D: usize>(path: &Path, scale: f64, offset: &[f64]) -> Result<Surface<D>, MeshError> {
    let failed = |message: String| MeshError::Read { path: path.display().to_string(), message };
    if D != 3 {
        return Err(failed(format!("an STL mesh is a 3D surface, the scene is {D}D")));
    }
    let mut file = std::fs::File::open(path).map_err(|e| failed(e.to_string()))?;
    let mesh = stl_io::read_stl(&mut file).map_err(|e| failed(e.to_string()))?;
    let shift = |a: usize| offset.get(a).copied().unwrap_or(0.0);
    let vertices: Vec<[f64; 3]> =
        mesh.vertices.iter().map(|v| std::array::from_fn(|a| scale * f64::from(v.0[a]) + shift(a))).collect();
    let faces: Vec<[usize; 3]> = mesh.faces.iter().map(|f| f.vertices).collect();
    check_closed(&vertices, &faces)?;
    let points = vertices.iter().map(|v| Vector::<D>::from_fn(|a, _| v[a])).collect();
    let faces = faces.iter().map(|f| std::array::from_fn(|k| f[k])).collect();
    Ok(Surface::mesh(points, faces))
}

/// Checks that the triangles `faces` (indices into `vertices` [m]) bound a solid: see the
/// module documentation.
pub fn check_closed(vertices: &[[f64; 3]], faces: &[[usize; 3]]) -> Result<(), MeshError> {
    if faces.is_empty() {
        return Err(MeshError::Empty);
    }
    let point = |i: usize| nalgebra::Vector3::from(vertices[i]);
    for (t, f) in faces.iter().enumerate() {
        if (point(f[1]) - point(f[0])).cross(&(point(f[2]) - point(f[0]))).norm() == 0.0 {
            return Err(MeshError::Degenerate { triangle: t });
        }
    }
    // Each directed edge (from, to) and the triangles running along it.
    let mut directed: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (t, f) in faces.iter().enumerate() {
        for k in 0..3 {
            directed.entry((f[k], f[(k + 1) % 3])).or_default().push(t);
        }
    }
    // Deterministic order, so that the same mesh always reports the same edge.
    let mut edges: Vec<_> = directed.iter().collect();
    edges.sort();
    for (&(from, to), along) in edges {
        let against = directed.get(&(to, from)).map_or(0, Vec::len);
        let count = along.len() + against;
        if count != 2 {
            return Err(MeshError::Open { from: vertices[from], to: vertices[to], count, triangle: along[0] });
        }
        if along.len() == 2 {
            return Err(MeshError::Orientation {
                first: along[0],
                second: along[1],
                from: vertices[from],
                to: vertices[to],
            });
        }
    }
    self_intersection(vertices, faces)
}

/// The first pair of triangles sharing no vertex of which an edge of one crosses the other, by a
/// sweep over the triangles' boxes along x.
fn self_intersection(vertices: &[[f64; 3]], faces: &[[usize; 3]]) -> Result<(), MeshError> {
    let point = |i: usize| nalgebra::Vector3::from(vertices[i]);
    let bounds: Vec<_> = faces
        .iter()
        .map(|f| {
            let lo = point(f[0]).inf(&point(f[1])).inf(&point(f[2]));
            let hi = point(f[0]).sup(&point(f[1])).sup(&point(f[2]));
            (lo, hi)
        })
        .collect();
    let mut order: Vec<usize> = (0..faces.len()).collect();
    order.sort_by(|&a, &b| bounds[a].0.x.total_cmp(&bounds[b].0.x));
    for (k, &s) in order.iter().enumerate() {
        for &t in &order[k + 1..] {
            if bounds[t].0.x > bounds[s].1.x {
                break;
            }
            let overlap = (1..3).all(|a| bounds[t].0[a] <= bounds[s].1[a] && bounds[s].0[a] <= bounds[t].1[a]);
            if !overlap || faces[s].iter().any(|v| faces[t].contains(v)) {
                continue;
            }
            let crosses = |edges_of: usize, triangle: usize| {
                let f = faces[edges_of];
                let g = faces[triangle].map(point);
                (0..3).any(|e| segment_crosses_triangle(&point(f[e]), &point(f[(e + 1) % 3]), &g))
            };
            if crosses(s, t) || crosses(t, s) {
                let (first, second) = (s.min(t), s.max(t));
                return Err(MeshError::SelfIntersecting { first, second });
            }
        }
    }
    Ok(())
}

/// Whether the segment `p`–`q` meets the triangle `t` (Möller & Trumbore 1997, with the ray's
/// parameter limited to the segment).
fn segment_crosses_triangle(
    p: &nalgebra::Vector3<f64>,
    q: &nalgebra::Vector3<f64>,
    t: &[nalgebra::Vector3<f64>; 3],
) -> bool {
    let direction = q - p;
    let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
    let h = direction.cross(&e2);
    let det = e1.dot(&h);
    if det.abs() < 1e-14 * e1.norm() * e2.norm() * direction.norm() {
        return false; // parallel to the triangle's plane
    }
    let s = p - t[0];
    let u = s.dot(&h) / det;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let r = s.cross(&e1);
    let v = direction.dot(&r) / det;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    let along = e2.dot(&r) / det;
    (0.0..=1.0).contains(&along)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit cube's 8 corners and 12 triangles, outward.
    fn cube() -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
        let corners = (0..8).map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64]).collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let faces = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        (corners, faces)
    }

    #[test]
    fn a_cube_is_closed_and_each_defect_is_named() {
        let (vertices, faces) = cube();
        assert_eq!(check_closed(&vertices, &faces), Ok(()));
        // A missing triangle opens three edges.
        let open = &faces[1..];
        assert!(matches!(check_closed(&vertices, open), Err(MeshError::Open { count: 1, .. })));
        // A triangle turned the other way runs along its neighbours' edges in their direction.
        let mut flipped = faces.clone();
        flipped[3] = [flipped[3][0], flipped[3][2], flipped[3][1]];
        assert!(matches!(check_closed(&vertices, &flipped), Err(MeshError::Orientation { .. })));
        // A triangle with two corners at one place.
        let mut flat = faces.clone();
        flat.push([0, 0, 1]);
        assert!(matches!(check_closed(&vertices, &flat), Err(MeshError::Degenerate { triangle: 12 })));
        // Two cubes, the second shifted by half a side: each closed, together crossing.
        let mut both = vertices.clone();
        both.extend(vertices.iter().map(|v| [v[0] + 0.5, v[1] + 0.5, v[2] + 0.5]));
        let mut two = faces.clone();
        two.extend(faces.iter().map(|f| f.map(|i| i + 8)));
        assert!(matches!(check_closed(&both, &two), Err(MeshError::SelfIntersecting { .. })));
        // Apart, they are two closed solids.
        let mut apart = vertices.clone();
        apart.extend(vertices.iter().map(|v| [v[0] + 2.0, v[1], v[2]]));
        assert_eq!(check_closed(&apart, &two), Ok(()));
    }
}
