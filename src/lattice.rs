//! Particle lattices: regular cell-centred grids and seeded random perturbations of them.

use crate::domain::{Domain, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Cell-centred lattice points `min + (k + ½) Δx` filling the box `[min, max)`, with
/// `round((max − min)/Δx)` points per axis; the last axis varies fastest.
pub fn regular<const D: usize>(min: &Vector<D>, max: &Vector<D>, dx: f64) -> Vec<Vector<D>> {
    let counts: [usize; D] = std::array::from_fn(|a| (((max[a] - min[a]) / dx).round().max(0.0)) as usize);
    let total: usize = counts.iter().product();
    let mut points = Vec::with_capacity(total);
    for linear in 0..total {
        let mut rest = linear;
        let mut x = *min;
        for a in (0..D).rev() {
            let k = rest % counts[a];
            rest /= counts[a];
            x[a] = min[a] + (k as f64 + 0.5) * dx;
        }
        points.push(x);
    }
    points
}

/// Moves each point by a uniform random offset in `[−amplitude, amplitude]` per axis
/// (`amplitude` in m, e.g. `0.2 Δx`), from a seeded ChaCha8 stream so lattices repeat
/// exactly; positions are wrapped back into `domain` along its periodic axes.
pub fn perturb<const D: usize>(points: &mut [Vector<D>], amplitude: f64, seed: u64, domain: &Domain<D>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for x in points.iter_mut() {
        for a in 0..D {
            x[a] += rng.random_range(-amplitude..=amplitude);
        }
        *x = domain.wrap(x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regular_lattice_counts_and_spacing() {
        let points = regular(&Vector::<2>::zeros(), &Vector::<2>::new(1.0, 0.5), 0.1);
        assert_eq!(points.len(), 50);
        assert!((points[0] - Vector::<2>::new(0.05, 0.05)).norm() < 1e-15);
        assert!((points[1] - Vector::<2>::new(0.05, 0.15)).norm() < 1e-15);
        let points3 = regular(&Vector::<3>::zeros(), &Vector::<3>::repeat(1.0), 0.25);
        assert_eq!(points3.len(), 64);
    }

    #[test]
    fn perturbation_is_seeded_and_bounded() {
        let domain = Domain::<2>::new(Vector::<2>::zeros(), Vector::<2>::repeat(1.0), [true, true]).unwrap();
        let base = regular(domain.min(), domain.max(), 0.1);
        let mut a = base.clone();
        let mut b = base.clone();
        perturb(&mut a, 0.03, 7, &domain);
        perturb(&mut b, 0.03, 7, &domain);
        assert_eq!(a, b);
        for (p, q) in a.iter().zip(&base) {
            assert!(domain.displacement(p, q).amax() <= 0.03 + 1e-15);
            assert!(domain.contains(p));
        }
    }
}
