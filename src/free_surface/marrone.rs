//! Detector 3: Marrone, Colagrossi, Le Touzé & Graziani, "Fast free-surface detection and
//! level-set function definition in SPH solvers", J. Comput. Phys. 229 (2010) 3652–3663
//! (the detector of the paper, section 6.1, its reference \[20\]).
//!
//! **Step 1 (eigenvalue).** The renormalisation moment (dimensionless)
//!
//! ```text
//! M_i = Σ_j V_j (x_j − x_i) ⊗ ∇W_ij
//! ```
//!
//! is the identity on a complete regular neighbourhood, and loses rank as the neighbourhood is
//! truncated: its smallest eigenvalue `λ_i` (of the symmetric part) is about 1 inside, about 0.5
//! on a flat surface and about 0 on a filament or an isolated particle. With the thresholds of
//! [`MarroneParams`] the particles split into
//! `E` (`λ_i ≤ 0.2`: jets and drops, flagged `FREE_SURFACE | ISOLATED` at once),
//! `I` (`λ_i > 0.75`: interior, no flag, zero normal) and
//! `B` (the rest: candidates for step 2).
//!
//! **Compression veto (an exisph addition, on by default).** The moment is blind to particles
//! piled on top of each other: a pair at distance `r` adds `V r ⊗ ∇W ∝ r²` to `M_i`, nothing
//! as `r → 0`. In a dam break the surge's front particles (at `p = 0`, so with no pressure
//! holding them off the wall) are put back onto the wall and pile up in the far corner, each
//! within `Δx/50` of the others and of its own ghosts: their `λ` is that of the few particles
//! farther away, so they are flagged `E` at `p = 0`, nothing pushes them apart and the pile
//! grows until the first interior particle to reach it is shot out (the blow-up of the
//! Δx = 0.05 dam break at t ≈ 0.9 s and of the thin jet, measured before this veto). The
//! Shepard sum `S_i = Σ_j V_j W_ij` (self term and ghosts included; dimensionless, 1 in a full
//! neighbourhood, about 0.5 on a flat surface) sees the pile: a candidate with
//! `S_i ≥ compressed_above` (default 1) is interior. Set `compressed_above = inf` for the plain
//! detector of Marrone et al.
//!
//! **Normal.** For `B` the renormalised gradient of the colour function,
//! `n_i = ν_i/|ν_i|` with `ν_i = −L_iᵀ Σ_j V_j ∇W_ij` and `L_i = M_i⁻¹` (the transpose as in
//! [`Sph::gradient_renormalised`]; `M_i` is symmetric here since `∇W_ij ∥ r_ij`), falling back to
//! the plain colour gradient `−Σ_j V_j ∇W_ij` where `M_i` is singular (`λ_i ≤`
//! [`SINGULAR_EIGENVALUE`]). For `E` the plain colour gradient: there `M_i` is nearly singular
//! and its inverse amplifies the transverse part by `1/λ_i` — on a perturbed jet one particle
//! thick (`λ ≈ 5·10⁻³`) the renormalised normals at the jet's ends came out 79° off the truth
//! (`study free-surface`), the plain colour gradient within 7°.
//!
//! **Step 2 (umbrella scan) for `B`.** With `T = x_i + h n_i`, the particle is on the free
//! surface if and only if no neighbour `j` (within the kernel support) lies in the "umbrella"
//! region above it:
//!
//! ```text
//! |x_j − x_i| ≥ √2 h  and  |x_j − T| < h,          or
//! |x_j − x_i| < √2 h  and  |n·(x_j − T)| + |(x_j − T) − (n·(x_j − T)) n| < h
//! ```
//!
//! (in 2D the second norm is `|τ·(x_j − T)|`, so the near region is the square of half-diagonal
//! `h` centred on `T`; in 3D it is the double cone of that profile). Distances are minimum images
//! on periodic axes (`x_j − x_i = −r_ij`).
//!
//! Cost: one pass for `M_i` and one pass over the rows for `λ_i`, the normal and (for `B`
//! only) the scan; `M_i` and `λ_i` are kept in the struct, so after the first call on a given
//! number of rows nothing is allocated.

use super::{set_surface, unit_or_zero, Detector};
use crate::domain::Vector;
use crate::operators::{renormalisation_inverse, smallest_eigenvalue, Matrix, Sph, RENORMALISABLE_ABOVE};
use crate::particles::Flags;
use rayon::prelude::*;

/// Below this smallest eigenvalue `M_i` is treated as singular and the plain colour gradient
/// gives the normal (the inverse would amplify round-off by `1/λ_i`).
pub const SINGULAR_EIGENVALUE: f64 = 1e-6;

/// The two eigenvalue thresholds of step 1 (Marrone et al. 2010, section 2.1) and the
/// compression veto.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarroneParams {
    /// `λ_i ≤ isolated_below`: jets and drops (set `E`), free surface without the scan (0.2).
    pub isolated_below: f64,
    /// `λ_i > interior_above`: interior (set `I`), not scanned (0.75).
    pub interior_above: f64,
    /// A candidate whose Shepard sum `Σ_j V_j W_ij` reaches this is interior (1; `inf`
    /// switches the veto off). See the module documentation.
    pub compressed_above: f64,
}

impl Default for MarroneParams {
    fn default() -> Self {
        Self { isolated_below: RENORMALISABLE_ABOVE, interior_above: 0.75, compressed_above: 1.0 }
    }
}

/// Marrone et al.'s two-step detector, with its scratch arrays.
#[derive(Debug, Clone)]
pub struct Marrone<const D: usize> {
    pub params: MarroneParams,
    /// `M_i` of each row of the last call.
    moment: Vec<Matrix<D>>,
    /// `λ_i`, the smallest eigenvalue of `M_i`, of each row of the last call.
    eigenvalue: Vec<f64>,
}

impl<const D: usize> Marrone<D> {
    /// A detector with these thresholds; the scratch arrays grow on the first call.
    pub fn new(params: MarroneParams) -> Self {
        Self { params, moment: Vec::new(), eigenvalue: Vec::new() }
    }

    /// The smallest eigenvalue `λ_i` of `M_i` of each row classified by the last
    /// [`detect`](Detector::detect) (dimensionless; 1 inside a regular lattice).
    pub fn eigenvalues(&self) -> &[f64] {
        &self.eigenvalue
    }
}

/// Whether some neighbour of `i` lies in the umbrella region of `T = x_i + h n` (so `i` is
/// not on the free surface).
fn umbrella_covered<const D: usize>(sph: &Sph<'_, D>, i: usize, n: &Vector<D>) -> bool {
    let h = sph.kernel.h();
    let near_sq = 2.0 * h * h;
    let mut covered = false;
    sph.for_each_neighbour(i, |_, r_ij, _, _| {
        if covered {
            return;
        }
        // x_j − T = (x_j − x_i) − h n = −r_ij − h n.
        let to_j = -r_ij - n * h;
        covered = if r_ij.norm_squared() >= near_sq {
            to_j.norm_squared() < h * h
        } else {
            let along = n.dot(&to_j);
            along.abs() + (to_j - n * along).norm() < h
        };
    });
    covered
}

impl<const D: usize> Detector<D> for Marrone<D> {
    fn name(&self) -> &'static str {
        "marrone"
    }

    /// One full pass (the moment) and one over the candidates only (the normal and the scan).
    fn passes(&self) -> u32 {
        2
    }

    fn detect(&mut self, sph: &Sph<'_, D>, _mass: &[f64], flags: &mut [Flags], normal: &mut [Vector<D>]) {
        let rows = sph.neighbours.len();
        if self.moment.len() < rows {
            self.moment.resize(rows, Matrix::<D>::zeros());
            self.eigenvalue.resize(rows, 0.0);
        }
        sph.renormalisation_moment(&mut self.moment);
        let MarroneParams { isolated_below, interior_above, compressed_above } = self.params;
        let self_weight = sph.kernel.value(0.0);
        let moment = &self.moment[..rows];
        flags[..rows]
            .par_iter_mut()
            .zip(normal[..rows].par_iter_mut())
            .zip(self.eigenvalue[..rows].par_iter_mut())
            .enumerate()
            .for_each(|(i, ((flag, n), lambda))| {
                let m = &moment[i];
                *lambda = smallest_eigenvalue(m);
                if *lambda > interior_above {
                    set_surface(flag, false, false);
                    *n = Vector::<D>::zeros();
                    return;
                }
                // The colour gradient and the Shepard sum in one pass over the neighbours.
                let (mut colour, mut shepard) = (Vector::<D>::zeros(), sph.volume[i] * self_weight);
                sph.for_each_neighbour(i, |j, r_ij, w, f| {
                    colour += r_ij * (sph.volume[j] * f);
                    shepard += sph.volume[j] * w;
                });
                if shepard >= compressed_above {
                    set_surface(flag, false, false);
                    *n = Vector::<D>::zeros();
                    return;
                }
                let renormalised = match renormalisation_inverse(m, isolated_below.max(SINGULAR_EIGENVALUE)) {
                    Some(l) => l.transpose() * colour,
                    None => colour,
                };
                *n = unit_or_zero(-renormalised);
                if *lambda <= isolated_below {
                    set_surface(flag, true, true);
                } else {
                    let surface = !umbrella_covered(sph, i, n);
                    set_surface(flag, surface, false);
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::free_surface::test_geometry::{box_depth, box_outward};
    use crate::kernel::{Kernel, KernelKind};
    use crate::lattice;
    use crate::neighbours::{NeighbourList, NeighbourSearch};

    /// Positions with their neighbour list in an open box around them.
    struct Set<const D: usize> {
        domain: Domain<D>,
        kernel: Kernel<D>,
        position: Vec<Vector<D>>,
        list: NeighbourList,
        dx: f64,
    }

    impl<const D: usize> Set<D> {
        fn new(position: Vec<Vector<D>>, dx: f64) -> Self {
            let lo = position.iter().fold(Vector::<D>::repeat(f64::INFINITY), |a, x| a.inf(x));
            let hi = position.iter().fold(Vector::<D>::repeat(f64::NEG_INFINITY), |a, x| a.sup(x));
            let pad = Vector::<D>::repeat(4.0 * dx);
            let domain = Domain::new(lo - pad, hi + pad, [false; D]).unwrap();
            let kernel = Kernel::new(KernelKind::CubicSpline, 1.3 * dx).unwrap();
            let mut search = NeighbourSearch::new(&domain, kernel.support()).unwrap();
            let mut list = NeighbourList::new();
            search.build(&position, position.len(), &mut list).unwrap();
            Self { domain, kernel, position, list, dx }
        }

        /// Runs the default detector: flags, normals and the detector (for its eigenvalues).
        fn detect(&self) -> (Vec<Flags>, Vec<Vector<D>>, Marrone<D>) {
            let n = self.position.len();
            self.detect_with(MarroneParams::default(), vec![Flags::empty(); n], vec![Vector::<D>::zeros(); n])
        }

        /// Runs the detector of `params` over `flags` and `normal` as they stand.
        fn detect_with(
            &self,
            params: MarroneParams,
            mut flags: Vec<Flags>,
            mut normal: Vec<Vector<D>>,
        ) -> (Vec<Flags>, Vec<Vector<D>>, Marrone<D>) {
            let volume = vec![self.dx.powi(D as i32); self.position.len()];
            let mass = vec![1000.0 * volume[0]; self.position.len()];
            let sph = Sph {
                domain: &self.domain,
                kernel: &self.kernel,
                neighbours: &self.list,
                position: &self.position,
                volume: &volume,
            };
            let mut detector = Marrone::<D>::new(params);
            detector.detect(&sph, &mass, &mut flags, &mut normal);
            (flags, normal, detector)
        }
    }

    fn surface(flag: Flags) -> bool {
        flag.contains(Flags::FREE_SURFACE)
    }

    /// Angle between two vectors [degrees].
    fn angle<const D: usize>(a: &Vector<D>, b: &Vector<D>) -> f64 {
        (a.dot(b) / (a.norm() * b.norm())).clamp(-1.0, 1.0).acos().to_degrees()
    }

    #[test]
    fn eigenvalue_is_one_inside_a_lattice_and_about_a_half_on_a_flat_side() {
        let dx = 0.05;
        let set = Set::new(lattice::regular(&Vector::<2>::zeros(), &Vector::<2>::repeat(1.0), dx), dx);
        let (_, _, detector) = set.detect();
        for (i, x) in set.position.iter().enumerate() {
            let edge = x.iter().map(|&c| c.min(1.0 - c)).fold(f64::INFINITY, f64::min);
            let lambda = detector.eigenvalues()[i];
            if edge > 3.0 * dx {
                assert!((lambda - 1.0).abs() < 0.02, "λ = {lambda} at {x:?}");
            }
            // Outer layer, away from the corners: half the neighbourhood is missing.
            let across = x.iter().map(|&c| c.min(1.0 - c)).fold(f64::NEG_INFINITY, f64::max);
            if edge < dx && across > 3.0 * dx {
                assert!((0.3..0.75).contains(&lambda), "λ = {lambda} at {x:?}");
            }
        }
    }

    /// Checks that the particles where `outer` holds are flagged with normals within 10° of
    /// `outward`, and that those more than two layers in (`depth > 2 Δx`) are not flagged and
    /// have no normal.
    fn check_layers<const D: usize>(
        set: &Set<D>,
        outer: impl Fn(&Vector<D>) -> bool,
        depth: impl Fn(&Vector<D>) -> f64,
        outward: impl Fn(&Vector<D>) -> Vector<D>,
    ) {
        let (flags, normal, _) = set.detect();
        for (i, x) in set.position.iter().enumerate() {
            if outer(x) {
                assert!(surface(flags[i]), "outer particle {i} at {x:?} not flagged");
                let error = angle(&normal[i], &outward(x));
                assert!(error < 10.0, "normal {:?} at {x:?} is {error:.1}° off", normal[i]);
            } else if depth(x) > 2.0 * set.dx {
                assert!(!surface(flags[i]), "interior particle {i} at {x:?} flagged");
                assert_eq!(normal[i], Vector::<D>::zeros());
            }
        }
    }

    #[test]
    fn square_outer_layer_flagged_with_outward_normals() {
        let dx = 0.05;
        let set = Set::new(lattice::regular(&Vector::<2>::zeros(), &Vector::<2>::repeat(1.0), dx), dx);
        check_layers(&set, |x| box_depth(x) < dx, box_depth, |x| box_outward(x, dx));
    }

    #[test]
    fn disc_outer_layer_flagged_with_radial_normals() {
        let dx = 0.05;
        let centre = Vector::<2>::repeat(0.5);
        let radius = 0.4;
        let position: Vec<Vector<2>> = lattice::regular(&Vector::<2>::zeros(), &Vector::<2>::repeat(1.0), dx)
            .into_iter()
            .filter(|x| (x - centre).norm() < radius)
            .collect();
        let set = Set::new(position, dx);
        // The outer layer of the lattice disc is a staircase: the particles with a lattice
        // site missing next to them along an axis.
        let inside = |x: &Vector<2>| (x - centre).norm() < radius;
        let outer = |x: &Vector<2>| (0..2).any(|a| [-dx, dx].iter().any(|&s| !inside(&(x + Vector::<2>::ith(a, s)))));
        check_layers(&set, outer, |x| radius - (x - centre).norm(), |x| x - centre);
    }

    #[test]
    fn a_cube_outer_layer_flagged_in_3d() {
        let dx = 0.1;
        let set = Set::new(lattice::regular(&Vector::<3>::zeros(), &Vector::<3>::repeat(1.0), dx), dx);
        check_layers(&set, |x| box_depth(x) < dx, box_depth, |x| box_outward(x, dx));
    }

    #[test]
    fn a_jet_one_particle_thick_is_all_isolated() {
        let dx = 0.05;
        let position: Vec<Vector<2>> = (0..40).map(|k| Vector::<2>::new(k as f64 * dx, 0.0)).collect();
        let set = Set::new(position, dx);
        let (flags, _, detector) = set.detect();
        for (i, flag) in flags.iter().enumerate() {
            assert!(flag.contains(Flags::FREE_SURFACE) && flag.contains(Flags::ISOLATED), "jet particle {i}");
            assert!(detector.eigenvalues()[i].abs() < 1e-12);
        }
    }

    #[test]
    fn a_sheet_one_particle_thick_is_all_flagged_in_3d() {
        let dx = 0.1;
        let position: Vec<Vector<3>> = lattice::regular(&Vector::<3>::zeros(), &Vector::<3>::new(1.0, 1.0, dx), dx);
        let set = Set::new(position, dx);
        let (flags, _, _) = set.detect();
        assert!(flags.iter().all(|&f| surface(f)));
    }

    #[test]
    fn a_pile_of_particles_is_interior_with_the_compression_veto_and_isolated_without() {
        let dx = 0.05;
        // Eight particles within Δx/1000 of one point: the moment sees nothing (λ ≈ 0), the
        // Shepard sum is 8 V W(0) ≈ 2.
        let position: Vec<Vector<2>> =
            (0..8).map(|k| Vector::<2>::new(0.5 + 5e-5 * (k % 3) as f64, 0.5 + 5e-5 * (k / 3) as f64)).collect();
        let set = Set::new(position, dx);
        let (flags, normal, detector) = set.detect();
        assert!(detector.eigenvalues().iter().all(|&l| l < 1e-3), "{:?}", detector.eigenvalues());
        assert!(flags.iter().all(|&f| !surface(f)), "{flags:?}");
        assert!(normal.iter().all(|n| *n == Vector::<2>::zeros()));
        let plain = MarroneParams { compressed_above: f64::INFINITY, ..Default::default() };
        let n = set.position.len();
        let (flags, _, _) = set.detect_with(plain, vec![Flags::empty(); n], vec![Vector::<2>::zeros(); n]);
        assert!(flags.iter().all(|f| f.contains(Flags::FREE_SURFACE) && f.contains(Flags::ISOLATED)), "{flags:?}");
    }

    #[test]
    fn stale_flags_and_normals_are_overwritten() {
        let dx = 0.05;
        let set = Set::new(lattice::regular(&Vector::<2>::zeros(), &Vector::<2>::repeat(1.0), dx), dx);
        let n = set.position.len();
        let (flags, normal, _) =
            set.detect_with(MarroneParams::default(), vec![Flags::FREE_SURFACE; n], vec![Vector::<2>::repeat(1.0); n]);
        let centre = set.position.iter().position(|x| (x - Vector::<2>::repeat(0.5)).amax() < dx).unwrap();
        assert!(!surface(flags[centre]));
        assert_eq!(normal[centre], Vector::<2>::zeros());
    }
}
