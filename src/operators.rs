//! SPH operators as plain functions of a neighbour list, testable without a solver.
//!
//! Notation (paper, section 3): `r_ij = x_i − x_j` (minimum image on periodic axes),
//! `∇W_ij = ∇_i W(r_ij) = F_ij r_ij` with `F_ij = (dW/dr)/r ≤ 0`, and `V_j = m_j/ρ_j`.
//! Every operator computes rows `0..neighbours.len()` (the query particles) into an
//! output slice of that length, in parallel over particles, without allocating.
//! The neighbour list excludes `j = i`; the self term is added where it is non-zero
//! (interpolation and density: `W(0) V_i`; every gradient-based sum has none).

use crate::domain::{Domain, Vector};
use crate::kernel::Kernel;
use crate::neighbours::NeighbourList;
use crate::scene::PressureGradientForm;
use nalgebra::SMatrix;
use rayon::prelude::*;

/// A `D × D` matrix.
pub type Matrix<const D: usize> = SMatrix<f64, D, D>;

/// The pressure term of a pair `(i, j)` in the correction's gradient
/// `∇p_i = Σ_j V_j P_ij ∇W_ij` (eq 8, with the background pressure `p_b` of eq 12), in the
/// form `P_ij = p_j + own_i` where `own_i` depends on particle `i` alone, so the inner loop
/// over neighbours is one addition whatever the form ([`PressureGradientForm`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressurePairs {
    pub form: PressureGradientForm,
    /// The background pressure `p_b` [Pa] (0 if none is declared).
    pub background: f64,
}

impl PressurePairs {
    /// `own_i` of particle `i` at pressure `pressure_i` [Pa]: `P_i + p_b` for the symmetric
    /// pair `P_i + P_j`, `p_b − P_i` for the difference `P_j − P_i` (`P = p + p_b`).
    /// `free_surface`: `i` is flagged free surface (the tensile control keeps the symmetric
    /// form there, Sun et al. 2017).
    #[inline(always)]
    pub fn own(&self, pressure_i: f64, free_surface: bool) -> f64 {
        let symmetric = match self.form {
            PressureGradientForm::Symmetric => true,
            PressureGradientForm::Difference => false,
            PressureGradientForm::TensileControl => pressure_i + self.background >= 0.0 || free_surface,
        };
        // p_b + P_i and p_b − P_i.
        if symmetric {
            pressure_i + 2.0 * self.background
        } else {
            -pressure_i
        }
    }
}

/// What an operator needs: the geometry of one particle set and its neighbour list.
#[derive(Debug, Clone, Copy)]
pub struct Sph<'a, const D: usize> {
    pub domain: &'a Domain<D>,
    pub kernel: &'a Kernel<D>,
    pub neighbours: &'a NeighbourList,
    /// Positions of all particles the list refers to (queries and candidates) [m].
    pub position: &'a [Vector<D>],
    /// Volumes `V_j` of all particles [m³].
    pub volume: &'a [f64],
}

impl<'a, const D: usize> Sph<'a, D> {
    /// Calls `visit(j, r_ij, W_ij, F_ij)` for every neighbour `j` of `i` within the kernel
    /// support (a list built with a skin holds farther pairs too; they are skipped).
    #[inline(always)]
    pub fn for_each_neighbour(&self, i: usize, mut visit: impl FnMut(usize, Vector<D>, f64, f64)) {
        let x_i = self.position[i];
        let support_sq = self.kernel.support() * self.kernel.support();
        for &j in self.neighbours.of(i) {
            let j = j as usize;
            let r_ij = self.domain.displacement(&x_i, &self.position[j]);
            let r_sq = r_ij.norm_squared();
            if r_sq < support_sq {
                let (w, f) = self.kernel.value_and_gradient_factor(r_sq.sqrt());
                visit(j, r_ij, w, f);
            }
        }
    }

    /// Σ_j over the neighbours of `i` of `term(j, r_ij, W_ij, F_ij)`.
    #[inline(always)]
    pub fn sum<T, F>(&self, i: usize, zero: T, mut term: F) -> T
    where
        T: std::ops::AddAssign,
        F: FnMut(usize, Vector<D>, f64, f64) -> T,
    {
        let mut total = zero;
        self.for_each_neighbour(i, |j, r_ij, w, f| total += term(j, r_ij, w, f));
        total
    }

    fn rows(&self) -> usize {
        self.neighbours.len()
    }

    /// Interpolation (eq 4): `f_i = Σ_j f_j W_ij V_j`, self term included.
    pub fn interpolate(&self, field: &[f64], out: &mut [f64]) {
        let self_weight = self.kernel.value(0.0);
        out[..self.rows()].par_iter_mut().enumerate().for_each(|(i, out_i)| {
            let others = self.sum(i, 0.0, |j, _, w, _| field[j] * w * self.volume[j]);
            *out_i = others + field[i] * self_weight * self.volume[i];
        });
    }

    /// Density summation (eq 6): `ρ_i = Σ_j m_j W_ij` [kg/m³], self term included.
    pub fn density_summation(&self, mass: &[f64], out: &mut [f64]) {
        let self_weight = self.kernel.value(0.0);
        out[..self.rows()].par_iter_mut().enumerate().for_each(|(i, out_i)| {
            *out_i = self.sum(i, 0.0, |j, _, w, _| mass[j] * w) + mass[i] * self_weight;
        });
    }

    /// The symmetric pressure gradient (eq 8): `∇p_i = Σ_j V_j (p_i + p_j) ∇W_ij`.
    ///
    /// Conservative in pairs (it is what the momentum equation uses), but not zeroth-order
    /// consistent: where `Σ_j V_j ∇W_ij ≠ 0` (disordered particles, truncated support)
    /// it carries an error `2 p_i Σ_j V_j ∇W_ij`.
    pub fn gradient_symmetric(&self, field: &[f64], out: &mut [Vector<D>]) {
        out[..self.rows()].par_iter_mut().enumerate().for_each(|(i, out_i)| {
            let f_i = field[i];
            *out_i = self.sum(i, Vector::<D>::zeros(), |j, r_ij, _, f| r_ij * (self.volume[j] * (f_i + field[j]) * f));
        });
    }

    /// The difference-form gradient: `∇f_i = Σ_j V_j (f_j − f_i) ∇W_ij` (exact for
    /// constants, first-order consistent only where `Σ_j V_j r_ji ⊗ ∇W_ij = I`).
    pub fn gradient_difference(&self, field: &[f64], out: &mut [Vector<D>]) {
        out[..self.rows()].par_iter_mut().enumerate().for_each(|(i, out_i)| {
            let f_i = field[i];
            *out_i = self.sum(i, Vector::<D>::zeros(), |j, r_ij, _, f| r_ij * (self.volume[j] * (field[j] - f_i) * f));
        });
    }

    /// The renormalised gradient `∇f_i = L_iᵀ Σ_j V_j (f_j − f_i) ∇W_ij` with
    /// `L_i` from [`Sph::renormalisation_matrix`]: exact for linear fields.
    ///
    /// With `M_i = Σ_j V_j (x_j − x_i) ⊗ ∇W_ij` (so `M_i = Σ_j V_j r_ji ∇W_ijᵀ`), the sum
    /// of a linear field `a · x` is `M_iᵀ a`, hence the transpose of `L_i = M_i⁻¹`.
    pub fn gradient_renormalised(&self, field: &[f64], correction: &[Matrix<D>], out: &mut [Vector<D>]) {
        self.gradient_difference(field, out);
        out[..self.rows()].par_iter_mut().zip(correction.par_iter()).for_each(|(g, l)| *g = l.transpose() * *g);
    }

    /// Velocity divergence: `∇·u_i = Σ_j V_j (u_j − u_i) · ∇W_ij` [1/s].
    pub fn divergence(&self, velocity: &[Vector<D>], out: &mut [f64]) {
        out[..self.rows()].par_iter_mut().enumerate().for_each(|(i, out_i)| {
            let u_i = velocity[i];
            *out_i = self.sum(i, 0.0, |j, r_ij, _, f| self.volume[j] * f * (velocity[j] - u_i).dot(&r_ij));
        });
    }

    /// Morris' Laplacian (eq 7 and 9): `∇²f_i = 2 Σ_j V_j (f_i − f_j) (r_ij · ∇W_ij)/|r_ij|²`.
    ///
    /// Since `r_ij · ∇W_ij / |r_ij|² = F_ij`, this is `2 Σ_j V_j (f_i − f_j) F_ij`, with `F_ij`
    /// evaluated analytically as `f'(q)/(q h²)`, which stays bounded as `r → 0`; so the usual
    /// regulariser `η² = 0.01 h²` in the denominator (a bias of ~2 % at `r = Δx`) is not needed.
    pub fn laplacian(&self, field: &[f64], out: &mut [f64]) {
        out[..self.rows()].par_iter_mut().enumerate().for_each(|(i, out_i)| {
            let f_i = field[i];
            *out_i = 2.0 * self.sum(i, 0.0, |j, _, _, f| self.volume[j] * (f_i - field[j]) * f);
        });
    }

    /// Morris' Laplacian applied to each component of a vector field (the viscous term of
    /// eq 7 is `ν` times this) [field units / m²].
    pub fn laplacian_vector(&self, field: &[Vector<D>], out: &mut [Vector<D>]) {
        out[..self.rows()].par_iter_mut().enumerate().for_each(|(i, out_i)| {
            let f_i = field[i];
            *out_i = 2.0 * self.sum(i, Vector::<D>::zeros(), |j, _, _, f| (f_i - field[j]) * (self.volume[j] * f));
        });
    }

    /// The renormalisation moment `M_i = Σ_j V_j (x_j − x_i) ⊗ ∇W_ij` (dimensionless;
    /// the identity on a full, regular neighbourhood). Marrone's detector uses its
    /// smallest eigenvalue.
    pub fn renormalisation_moment(&self, out: &mut [Matrix<D>]) {
        out[..self.rows()].par_iter_mut().enumerate().for_each(|(i, out_i)| {
            *out_i = self.sum(i, Matrix::<D>::zeros(), |j, r_ij, _, f| {
                let grad = r_ij * f;
                (-r_ij) * grad.transpose() * self.volume[j]
            });
        });
    }

    /// The renormalisation matrix `L_i = M_i⁻¹`; where `M_i` is singular (an isolated
    /// particle, a one-dimensional filament), `L_i = I` (no correction) and the particle is
    /// counted in the returned number.
    pub fn renormalisation_matrix(&self, out: &mut [Matrix<D>]) -> usize {
        self.renormalisation_moment(out);
        out[..self.rows()]
            .par_iter_mut()
            .map(|m| match m.try_inverse() {
                Some(inverse) if inverse.iter().all(|v| v.is_finite()) => {
                    *m = inverse;
                    0
                }
                _ => {
                    *m = Matrix::<D>::identity();
                    1
                }
            })
            .sum()
    }

    /// The XSPH correction (eq 23): `Δu_i = ε Σ_j m_j/(ρ_i + ρ_j) (u_j − u_i) W_ij` [m/s].
    ///
    /// This is the paper's form; Monaghan's original writes `2 m_j/(ρ_i + ρ_j)`, so the
    /// paper's `ε = 0.5` is Monaghan's `ε = 0.25`.
    pub fn xsph_correction(
        &self,
        velocity: &[Vector<D>],
        mass: &[f64],
        density: &[f64],
        epsilon: f64,
        out: &mut [Vector<D>],
    ) {
        out[..self.rows()].par_iter_mut().enumerate().for_each(|(i, out_i)| {
            let (u_i, rho_i) = (velocity[i], density[i]);
            *out_i = epsilon
                * self.sum(i, Vector::<D>::zeros(), |j, _, w, _| {
                    (velocity[j] - u_i) * (mass[j] / (rho_i + density[j]) * w)
                });
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::KernelKind;
    use crate::lattice;
    use crate::neighbours::NeighbourSearch;

    /// `∇p_i = Σ_j V_j (p_j + own_i) ∇W_ij` on a periodic lattice perturbed by `perturbation`
    /// Δx, with `p = level + 3 x + 2 y` [Pa]. The linear field jumps at the periodic seam, so
    /// only the particles within 0.2 m of the centre, whose supports stay clear of it, are
    /// returned. Without a background pressure the symmetric and difference pair terms are
    /// checked against [`Sph::gradient_symmetric`] and [`Sph::gradient_difference`].
    fn gradients(pairs: PressurePairs, level: f64, perturbation: f64) -> Vec<Vector<2>> {
        let dx = 0.02;
        let domain = Domain::<2>::new(Vector::<2>::zeros(), Vector::<2>::repeat(1.0), [true; 2]).unwrap();
        let kernel = Kernel::<2>::new(KernelKind::CubicSpline, 1.3 * dx).unwrap();
        let mut position = lattice::regular(domain.min(), domain.max(), dx);
        lattice::perturb(&mut position, perturbation * dx, 7, &domain);
        let n = position.len();
        let volume = vec![dx * dx; n];
        let mut neighbours = NeighbourList::new();
        NeighbourSearch::new(&domain, kernel.support()).unwrap().build(&position, n, &mut neighbours).unwrap();
        let sph =
            Sph { domain: &domain, kernel: &kernel, neighbours: &neighbours, position: &position, volume: &volume };
        let pressure: Vec<f64> = position.iter().map(|x| level + 3.0 * x[0] + 2.0 * x[1]).collect();
        // Without a background pressure the two plain forms are the operators of this module.
        let mut operator = vec![Vector::<2>::zeros(); n];
        match pairs.form {
            PressureGradientForm::Symmetric => sph.gradient_symmetric(&pressure, &mut operator),
            PressureGradientForm::Difference => sph.gradient_difference(&pressure, &mut operator),
            PressureGradientForm::TensileControl => {}
        }
        let compare = pairs.background == 0.0 && pairs.form != PressureGradientForm::TensileControl;
        (0..n)
            .filter(|&i| (position[i] - Vector::<2>::repeat(0.5)).norm() < 0.2)
            .map(|i| {
                let own = pairs.own(pressure[i], false);
                let gradient =
                    sph.sum(i, Vector::<2>::zeros(), |j, r_ij, _, f| r_ij * (volume[j] * f * (pressure[j] + own)));
                if compare {
                    let scale = 1.0 + level.abs() / dx;
                    assert!((gradient - operator[i]).norm() < 1e-9 * scale, "{gradient:?} vs {:?}", operator[i]);
                }
                gradient
            })
            .collect()
    }

    fn largest_difference(a: &[Vector<2>], b: &[Vector<2>]) -> f64 {
        a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max)
    }

    #[test]
    fn the_pair_term_is_the_declared_form() {
        let pairs = |form, background| PressurePairs { form, background };
        let (p_i, p_j, p_b) = (-2.0, 5.0, 0.5);
        // P_i = p_i + p_b = −1.5 < 0 and P_j = 5.5.
        assert_eq!(p_j + pairs(PressureGradientForm::Symmetric, p_b).own(p_i, false), -1.5 + 5.5);
        assert_eq!(p_j + pairs(PressureGradientForm::Difference, 0.0).own(p_i, false), 7.0);
        assert_eq!(p_j + pairs(PressureGradientForm::TensileControl, p_b).own(p_i, false), 5.5 + 1.5);
        // The tensile control keeps the symmetric form where P_i ≥ 0 and on the free surface.
        assert_eq!(pairs(PressureGradientForm::TensileControl, p_b).own(p_i, true), p_i + 2.0 * p_b);
        assert_eq!(pairs(PressureGradientForm::TensileControl, p_b).own(1.0, false), 1.0 + 2.0 * p_b);
        assert_eq!(pairs(PressureGradientForm::TensileControl, 3.0).own(p_i, false), p_i + 6.0);
    }

    #[test]
    fn the_difference_form_is_blind_to_the_pressure_level_and_the_symmetric_is_not() {
        let form = |form| PressurePairs { form, background: 0.0 };
        let difference = form(PressureGradientForm::Difference);
        let symmetric = form(PressureGradientForm::Symmetric);
        let exact = Vector::<2>::new(3.0, 2.0);
        let (low, high) = (gradients(difference, 0.0, 0.1), gradients(difference, -1.0e4, 0.1));
        assert!(largest_difference(&low, &high) < 1e-9, "{}", largest_difference(&low, &high));
        // On the regular lattice it is the kernel normalisation's 1 % (`study operators`).
        let regular = gradients(difference, -1.0e4, 0.0);
        let error = regular.iter().map(|g| (g - exact).norm()).fold(0.0, f64::max);
        assert!(error < 0.02 * exact.norm(), "difference-form error {error}");
        // The symmetric form's error at a level of −1e4 Pa is twice that level times the kernel
        // gradient's sum over the perturbed lattice: far larger than the gradient itself.
        let shifted = gradients(symmetric, -1.0e4, 0.1);
        let error = shifted.iter().map(|g| (g - exact).norm()).fold(0.0, f64::max);
        assert!(error > 10.0 * exact.norm(), "symmetric-form error {error} at a level of −1e4 Pa");
        // Under a negative level the tensile control is the difference form, under a positive
        // one the symmetric form.
        let control = form(PressureGradientForm::TensileControl);
        assert_eq!(gradients(control, -1.0e4, 0.1), high);
        assert_eq!(gradients(control, 1.0e4, 0.1), gradients(symmetric, 1.0e4, 0.1));
    }
}
