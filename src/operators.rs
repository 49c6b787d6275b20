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
use nalgebra::SMatrix;
use rayon::prelude::*;

/// A `D × D` matrix.
pub type Matrix<const D: usize> = SMatrix<f64, D, D>;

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
