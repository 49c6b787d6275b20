//! The semi-implicit ISPH of section 4: the reference the explicit scheme is measured against.
//!
//! The step is the explicit scheme's ([`crate::schemes::explicit_isph`], through the shared
//! [`Projection`]): prediction (eq 10–11) with the viscous term and body force, ghosts at `r*`,
//! the correction with the symmetric gradient (eq 8, 12) and its background-pressure, XSPH and
//! shifting options, and the position update (eq 14). Only step 2 differs: the PPE is solved
//! to a tolerance, or exactly, every step instead of by Jacobi sweeps.
//!
//! # The two PPEs
//! Morris' Laplacian (eq 9) at `r*` is `∇²p_i = Σ_j A_ij (p_j − p_i)`, `A_ij = −2 V_j F_ij ≥ 0`
//! [1/m²], the same operator as [`crate::schemes::explicit_isph::jacobi_sweep`]. Rows are the
//! fluid particles `i`, unknowns their pressures `p^{n+1}` [Pa]:
//!
//! - ISPH_DF (eq 13). Taking the divergence of eq 12, `u^{n+1} = u* − (Δt/ρ0) ∇p`, and asking
//!   `∇·u^{n+1} = 0` gives `∇²p_i = (ρ0/Δt) ∇·u*_i` with the difference divergence
//!   `∇·u*_i = Σ_j V_j (u*_j − u*_i)·∇W_ij` [1/s]; units Pa/m² = kg/(m³ s²) on both sides. (Eq
//!   13 as printed carries a minus sign on the right that contradicts eq 12; the explicit
//!   scheme, and this one, use the sign that makes `u^{n+1}` divergence-free.)
//! - ISPH_DI (eq 16). `∇·((1/ρ0) ∇p_i) = (ρ0 − ρ*_i)/(ρ0 Δt²)`; multiplying by `ρ0`,
//!   `∇²p_i = (ρ0 − ρ*_i)/Δt²` [kg/(m³ s²) = Pa/m²], with `ρ*_i = m_i W(0) + Σ_j m_j W_ij` the
//!   density summation (eq 6, self term included) at `r*` over fluid and ghost particles. A
//!   compressed particle (`ρ* > ρ0`) gets a negative Laplacian, a pressure maximum, which
//!   pushes its neighbours away. To first order `ρ* − ρ^n = −ρ0 Δt ∇·u*`, so with `ρ^n = ρ0`
//!   the two sources agree.
//!
//! # Ghosts
//! A ghost's pressure is not an unknown: ghost `g` mirrors fluid source `s(g)` with
//! `p_g = p_s + c_g`, `c_g = ρ0 F · (x*_g − x*_s)` (the hydrostatic mirror of
//! [`crate::ghosts::GhostWalls::update_pressures`]). So a ghost neighbour contributes `A_ig`
//! to the coefficient of `p_{s(g)}` and `A_ig c_g` to the right-hand side; a particle's own
//! mirror (`s(g) = i`) cancels out of the matrix and leaves only `A_ig c_g`, the discrete
//! Neumann condition `∂p/∂n = ρ0 F · n`.
//!
//! # The linear system
//! Written with a positive diagonal, row `i` is `N_ii p_i − Σ_{k≠i} a_ik p_k = g_i` with
//! `N_ii = Σ_{j: s(j) ≠ i} A_ij`, `a_ik = Σ_{j: s(j) = k} A_ij` (a fluid `j` is its own `s(j)`)
//! and `g_i = Σ_g A_ig c_g − B_i` (`B_i` the source above); `N` is the matrix with diagonal
//! `N_ii` and off-diagonal entries `N_ik = −a_ik`. It is symmetric when all volumes are equal;
//! in general `K = diag(V) N` is (`V_i a_ik` sums `−2 V_i V_j F_ij`, and a ghost pair is
//! matched by the mirror pair across the same walls), with zero row sums and non-positive
//! off-diagonals: a weighted graph Laplacian, symmetric positive semi-definite. Conjugate
//! gradient and the Cholesky factorisation solve `K p = V ∘ g`; BiCGStab solves the row form
//! `N p = g`. Every solver reports the relative residual of the row form, `‖g − N p‖/‖g‖`,
//! recomputed from the assembled matrix after the solve.
//!
//! # The pressure level (null space)
//! Without a Dirichlet (free-surface) row every constant is in the null space of `N` and `K`,
//! so the scheme needs a closed or periodic domain ([`crate::simulation::World::closed`]) and
//! the fix below. Two parts:
//! 1. Consistency. `K p = V ∘ g` has a solution only if `Σ_i V_i g_i = 0`, the discrete form of
//!    "the net divergence of a closed domain is zero", which the SPH sums satisfy only
//!    approximately (the difference divergence is not antisymmetric in pairs; for ISPH_DI
//!    `Σ_j m_j W_ij` is not exactly `ρ0` even on a lattice). The right-hand side is made
//!    consistent by `g_i ← g_i − λ N_ii`, `λ = Σ_i V_i g_i / Σ_i V_i N_ii`. This is the correction
//!    the explicit scheme makes implicitly: a Jacobi sweep (eq 22) followed by pinning the mean
//!    shifts every `p_i` by the same constant, and the fixed point of the pinned sweeps solves
//!    exactly this system, so this scheme is the limit of the explicit one as the number of
//!    sweeps grows. (On a regular lattice `N_ii` is uniform and the change is the removal of
//!    the volume-weighted mean.) [`SolveInfo::consistency_change`] records its size.
//! 2. The level. Conjugate gradient and BiCGStab run on the consistent singular system as it
//!    is (Krylov methods converge on a consistent semi-definite system; the constant part of
//!    the iterate is never touched by `K`), and the direct solver grounds one particle:
//!    its row and column are replaced by the diagonal alone and its right-hand side by zero,
//!    which leaves the rest symmetric positive definite for Cholesky and is exact because,
//!    the right-hand side being consistent, the dropped equation is the negative sum of the
//!    others. Then the volume-weighted mean pressure is pinned to its initial value, as the
//!    explicit scheme does. Grounding was chosen over replacing a row by the mean constraint
//!    (a dense row, non-symmetric: LU with fill-in) and over a Lagrange multiplier (a
//!    symmetric indefinite bordered matrix that plain Cholesky cannot factor); no diagonal
//!    shift or noise changes the equations.
//!
//! # Solvers
//! The Krylov solvers are written here on the assembled faer matrix rather than taken from
//! faer: the matrix is stored as the transpose of the operator (column `i` holds row `i`), so
//! the product is a parallel loop of row dot products; the stopping test is on the row-form
//! residual that is reported; and faer 0.24.4's `conjugate_gradient` with
//! `InitialGuessStatus::Zero` was measured returning a wrong answer (relative residual 2.4).
//! When the recursively updated residual meets the tolerance the true residual is recomputed,
//! and the iteration restarts from it if it does not.
//!
//! One pass over the neighbour list assembles the matrix and the right-hand side together.

use crate::scene::{PpeSolver, PpeVariant, XsphTarget};
use crate::schemes::explicit_isph::{pin_mean_pressure, Projection, Shifting};
use crate::simulation::{SimulationError, World};
use crate::stages::{Stage, StageTimer};
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, SparseColMatRef, Triplet};
use faer::{MatMut, Side};
use rayon::prelude::*;
use thiserror::Error;

/// Rows per rayon task in the assembly and the vector operations.
const CHUNK: usize = 512;

/// A triplet slot of the assembly that holds no entry (dropped before the matrix is built).
const EMPTY: Triplet<usize, usize, f64> = Triplet::new(usize::MAX, usize::MAX, 0.0);

/// The relative residual above which a direct solve is reported as failed.
pub const DIRECT_TOLERANCE: f64 = 1e-8;

/// What one PPE solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveInfo {
    /// `"conjugate_gradient"`, `"bicgstab"` or `"direct"`.
    pub solver: &'static str,
    /// Unknowns (fluid particles).
    pub unknowns: usize,
    /// Stored entries of the assembled matrix.
    pub nonzeros: usize,
    /// Iterations (BiCGStab: two matrix products each; the direct solver: 0).
    pub iterations: usize,
    /// `‖g − N p‖/‖g‖` of the row form, recomputed after the solve (0 when `g = 0`).
    pub relative_residual: f64,
    /// The change made to the right-hand side to make it consistent, `‖λ N_ii‖/‖g‖` (see the
    /// module documentation): how far the discrete sources are from summing to zero.
    pub consistency_change: f64,
}

/// Why the PPE could not be solved.
#[derive(Debug, Error)]
pub enum PressureSolveError {
    #[error("{solver} did not converge in {iterations} iterations: relative residual {relative_residual:e} above the tolerance {tolerance:e}")]
    NotConverged { solver: &'static str, iterations: usize, relative_residual: f64, tolerance: f64 },
    #[error("{solver} broke down at iteration {iteration}: {reason}")]
    Breakdown { solver: &'static str, iteration: usize, reason: &'static str },
    #[error("direct: sparse Cholesky factorisation failed ({message}); is the fluid split into disconnected groups?")]
    Factorisation { message: String },
    #[error("direct: the solution leaves a relative residual {relative_residual:e} (above {DIRECT_TOLERANCE:e})")]
    Inaccurate { relative_residual: f64 },
    #[error("assembling the PPE matrix failed: {message}")]
    Assembly { message: String },
    #[error("the PPE of particle {particle} has a non-finite {what}")]
    NonFinite { particle: usize, what: &'static str },
}

impl PressureSolveError {
    fn at(self, step: u64, time: f64) -> SimulationError {
        SimulationError::PressureSolve { step, time, source: self }
    }
}

/// The terms of one assembled row.
#[derive(Debug, Clone, Copy, Default)]
struct Row {
    /// `N_ii` [1/m²] (0: no neighbour, no equation).
    diagonal: f64,
    /// `g_i` [Pa/m²].
    rhs: f64,
}

/// The work vectors of the solvers (sized once).
#[derive(Debug, Clone, Default)]
struct Work {
    /// Right-hand side of the solved form (`V ∘ g` or `g`).
    f: Vec<f64>,
    /// Row scaling of the solved form (`V` or 1): row-form residual = residual / scale.
    scale: Vec<f64>,
    /// Diagonal of the solved form (the Jacobi preconditioner).
    diagonal: Vec<f64>,
    x: Vec<f64>,
    r: Vec<f64>,
    r_hat: Vec<f64>,
    p: Vec<f64>,
    v: Vec<f64>,
    z: Vec<f64>,
    t: Vec<f64>,
    /// Matrix entries set to zero by grounding, restored after the factorisation.
    grounded: Vec<(usize, f64)>,
}

impl Work {
    fn size(&mut self, n: usize) {
        for v in [
            &mut self.f,
            &mut self.scale,
            &mut self.diagonal,
            &mut self.x,
            &mut self.r,
            &mut self.r_hat,
            &mut self.p,
            &mut self.v,
            &mut self.z,
            &mut self.t,
        ] {
            v.resize(n, 0.0);
        }
    }
}

/// State and work arrays of the semi-implicit scheme (no allocation of its own once warmed up;
/// faer allocates the matrix and the factorisation each step, as the pattern changes).
#[derive(Debug, Clone)]
pub struct SemiImplicitIsph<const D: usize> {
    variant: PpeVariant,
    solver: PpeSolver,
    /// The volume-weighted mean fluid pressure held fixed [Pa].
    mean_pressure: f64,
    projection: Projection<D>,
    /// One slot per fluid row (its diagonal) and per neighbour-list entry; `EMPTY` slots are
    /// dropped before the matrix is built.
    triplets: Vec<Triplet<usize, usize, f64>>,
    rows: Vec<Row>,
    /// Boxed to keep the scheme close in size to the explicit one (one `SchemeState` enum).
    work: Box<Work>,
    last: Option<SolveInfo>,
}

impl<const D: usize> SemiImplicitIsph<D> {
    /// The scheme for a closed or periodic domain whose volume-weighted mean pressure is held
    /// at `mean_pressure` [Pa].
    pub fn new(
        variant: PpeVariant,
        solver: PpeSolver,
        xsph: Option<(f64, XsphTarget)>,
        background_pressure: Option<f64>,
        shifting: Option<Shifting>,
        mean_pressure: f64,
    ) -> Self {
        Self {
            variant,
            solver,
            mean_pressure,
            projection: Projection::new(xsph, background_pressure, shifting),
            triplets: Vec::new(),
            rows: Vec::new(),
            work: Box::default(),
            last: None,
        }
    }

    /// What the last step's PPE solve did (`None` before the first step).
    pub fn last_solve(&self) -> Option<&SolveInfo> {
        self.last.as_ref()
    }

    /// The shared prediction and correction, with `r*` and `u*` of the last step.
    pub fn projection(&self) -> &Projection<D> {
        &self.projection
    }

    pub fn variant(&self) -> PpeVariant {
        self.variant
    }

    pub fn solver(&self) -> PpeSolver {
        self.solver
    }

    /// Advances `world` by `dt`; returns the number of passes over the neighbour list.
    pub fn step(
        &mut self,
        world: &mut World<D>,
        timer: &mut StageTimer,
        dt: f64,
        step: u64,
        time: f64,
    ) -> Result<u32, SimulationError> {
        let mut passes = self.projection.predict(world, timer, dt, step, time)?;
        timer.time(Stage::PressurePoisson, || self.solve_pressure(world, dt)).map_err(|e| e.at(step, time))?;
        passes += 1;
        passes += self.projection.correct(world, timer, dt);
        Ok(passes)
    }

    /// Assembles and solves the PPE at `r*`, pins the mean and sets the fluid and ghost
    /// pressures.
    fn solve_pressure(&mut self, world: &mut World<D>, dt: f64) -> Result<(), PressureSolveError> {
        let n = world.fluid_count();
        let symmetric = !matches!(self.solver, PpeSolver::BiCgStab { .. });
        self.assemble(world, dt, symmetric);
        let volume = &world.particles.volume[..n];

        // Consistency: g ← g − λ N_ii with λ = Σ V_i g_i / Σ V_i N_ii (rows with an equation).
        let (weighted, weight, squares) = self
            .rows
            .par_iter()
            .zip(volume.par_iter())
            .with_min_len(CHUNK)
            .map(|(row, v)| (row.rhs * v, row.diagonal * v, row.rhs * row.rhs))
            .reduce(|| (0.0, 0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
        let lambda = if weight > 0.0 { weighted / weight } else { 0.0 };
        let work = &mut self.work;
        work.size(n);
        let (mut norm_g, mut change) = (0.0, 0.0);
        for (i, row) in self.rows.iter_mut().enumerate() {
            if !row.rhs.is_finite() {
                return Err(PressureSolveError::NonFinite { particle: i, what: "right-hand side" });
            }
            row.rhs -= lambda * row.diagonal;
            change += (lambda * row.diagonal).powi(2);
            norm_g += row.rhs * row.rhs;
            let scale = if symmetric { volume[i] } else { 1.0 };
            work.scale[i] = scale;
            work.f[i] = scale * row.rhs;
        }
        let norm_g = norm_g.sqrt();
        let consistency_change = if squares > 0.0 { (change / squares).sqrt() } else { 0.0 };
        // The diagonal slots come first, one per row, in row order (see `assemble`).
        for (d, t) in work.diagonal.iter_mut().zip(&self.triplets[..n]) {
            *d = t.val;
        }
        self.triplets.retain(|t| t.row != usize::MAX);

        let mut matrix = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &self.triplets)
            .map_err(|e| PressureSolveError::Assembly { message: e.to_string() })?;
        work.x.copy_from_slice(&world.particles.pressure[..n]);
        let solver = solver_name(&self.solver);
        let (iterations, relative_residual) = if norm_g == 0.0 {
            // No source at all (a fluid at rest without body force): p is any constant.
            work.x.fill(0.0);
            (0, 0.0)
        } else {
            let iterations = match self.solver {
                PpeSolver::ConjugateGradient { tolerance, max_iterations } => {
                    conjugate_gradient(matrix.as_ref(), work, norm_g, tolerance, max_iterations)?
                }
                PpeSolver::BiCgStab { tolerance, max_iterations } => {
                    bicgstab(matrix.as_ref(), work, norm_g, tolerance, max_iterations)?
                }
                PpeSolver::Direct => direct(&mut matrix, work, &self.rows)?,
            };
            let relative_residual = residual(matrix.as_ref(), work) / norm_g;
            if matches!(self.solver, PpeSolver::Direct)
                && (relative_residual > DIRECT_TOLERANCE || relative_residual.is_nan())
            {
                return Err(PressureSolveError::Inaccurate { relative_residual });
            }
            (iterations, relative_residual)
        };
        if let Some(i) = work.x.iter().position(|x| !x.is_finite()) {
            return Err(PressureSolveError::NonFinite { particle: i, what: "pressure" });
        }

        pin_mean_pressure(&mut work.x, volume, self.mean_pressure);
        world.particles.pressure[..n].copy_from_slice(&work.x);
        if let Some(ghosts) = &world.ghosts {
            ghosts.update_pressures(&mut world.particles.pressure, self.projection.position_star(), n);
        }
        self.last = Some(SolveInfo {
            solver,
            unknowns: n,
            nonzeros: matrix.compute_nnz(),
            iterations,
            relative_residual,
            consistency_change,
        });
        Ok(())
    }

    /// One pass over the neighbour list at `r*`: the triplets of the solved form (`K = diag(V) N`
    /// when `symmetric`, else `N`), stored transposed (row `i` of the operator in column `i`),
    /// and each row's `N_ii` and `g_i`. Slot layout: the `n` diagonals first, then for row `i`
    /// the slots of its neighbour-list entries; slots without an entry (pairs beyond the kernel
    /// support, a particle's own mirror) are `EMPTY`.
    fn assemble(&mut self, world: &World<D>, dt: f64, symmetric: bool) {
        let n = world.fluid_count();
        let neighbours = &world.neighbours;
        let offsets = &neighbours.offsets[..=n];
        self.triplets.clear();
        self.triplets.resize(n + offsets[n], EMPTY);
        self.rows.resize(n, Row::default());
        let (diagonals, entries) = self.triplets.split_at_mut(n);

        let sph = self.projection.at_star(world);
        let (position, velocity) = (self.projection.position_star(), self.projection.velocity_star());
        let (volume, mass) = (&world.particles.volume, &world.particles.mass);
        let sources = world.ghosts.as_ref().map(|g| g.sources()).unwrap_or(&[]);
        let hydrostatic = world.ghosts.as_ref().and_then(|g| g.hydrostatic_gradient());
        let (rho0, variant) = (world.rho0, self.variant);
        let self_weight = world.kernel.value(0.0);
        // A particle without neighbours has no equation: p_i = 0 (as in the Jacobi sweep), with
        // a diagonal of the Laplacian's scale.
        let isolated = 1.0 / (world.kernel.h() * world.kernel.h());

        let visit = |i: usize,
                     diagonal_slot: &mut Triplet<usize, usize, f64>,
                     slots: &mut [Triplet<usize, usize, f64>],
                     row: &mut Row| {
            let scale = if symmetric { volume[i] } else { 1.0 };
            let u_i = velocity[i];
            let (mut diagonal, mut source, mut ghost_terms) = (0.0, 0.0, 0.0);
            let mut next = 0;
            sph.for_each_neighbour(i, |j, r_ij, w, f| {
                let a = -2.0 * volume[j] * f;
                let column = if j < n {
                    j
                } else {
                    let s = sources[j - n] as usize;
                    if let Some(gradient) = &hydrostatic {
                        ghost_terms += a * gradient.dot(&(position[j] - position[s]));
                    }
                    s
                };
                source += match variant {
                    PpeVariant::DivergenceFree => volume[j] * f * (velocity[j] - u_i).dot(&r_ij),
                    PpeVariant::DensityInvariant => mass[j] * w,
                };
                if column != i {
                    diagonal += a;
                    slots[next] = Triplet::new(column, i, -scale * a);
                    next += 1;
                }
            });
            slots[next..].fill(EMPTY);
            let b = match variant {
                PpeVariant::DivergenceFree => rho0 / dt * source,
                PpeVariant::DensityInvariant => (rho0 - (source + mass[i] * self_weight)) / (dt * dt),
            };
            *row = if diagonal > 0.0 { Row { diagonal, rhs: ghost_terms - b } } else { Row::default() };
            *diagonal_slot = Triplet::new(i, i, scale * if diagonal > 0.0 { diagonal } else { isolated });
        };
        assemble_rows(0, offsets, diagonals, entries, &mut self.rows, &visit);
    }
}

/// Runs `visit(i, diagonal slot, entry slots, row)` for every row, in parallel by halving.
fn assemble_rows<T: Send, R: Send, F>(
    start: usize,
    offsets: &[usize],
    diagonals: &mut [T],
    entries: &mut [T],
    rows: &mut [R],
    visit: &F,
) where
    F: Fn(usize, &mut T, &mut [T], &mut R) + Sync,
{
    if rows.len() <= CHUNK {
        let mut rest = entries;
        for (k, (row, diagonal)) in rows.iter_mut().zip(diagonals.iter_mut()).enumerate() {
            let i = start + k;
            let (mine, tail) = std::mem::take(&mut rest).split_at_mut(offsets[i + 1] - offsets[i]);
            visit(i, diagonal, mine, row);
            rest = tail;
        }
    } else {
        let mid = rows.len() / 2;
        let (rows_a, rows_b) = rows.split_at_mut(mid);
        let (diagonals_a, diagonals_b) = diagonals.split_at_mut(mid);
        let (entries_a, entries_b) = entries.split_at_mut(offsets[start + mid] - offsets[start]);
        rayon::join(
            || assemble_rows(start, offsets, diagonals_a, entries_a, rows_a, visit),
            || assemble_rows(start + mid, offsets, diagonals_b, entries_b, rows_b, visit),
        );
    }
}

fn solver_name(solver: &PpeSolver) -> &'static str {
    match solver {
        PpeSolver::ConjugateGradient { .. } => "conjugate_gradient",
        PpeSolver::BiCgStab { .. } => "bicgstab",
        PpeSolver::Direct => "direct",
    }
}

/// Row `i` of the operator (column `i` of the stored transpose) times `x`.
#[inline(always)]
fn row_times(matrix: SparseColMatRef<'_, usize, f64>, i: usize, x: &[f64]) -> f64 {
    let symbolic = matrix.symbolic();
    let range = symbolic.col_range(i);
    let (rows, values) = (&symbolic.row_idx()[range.clone()], &matrix.val()[range]);
    rows.iter().zip(values).map(|(&k, v)| v * x[k]).sum()
}

/// `y = A x`; returns `x · y`.
fn product(matrix: SparseColMatRef<'_, usize, f64>, x: &[f64], y: &mut [f64]) -> f64 {
    y.par_iter_mut()
        .enumerate()
        .with_min_len(CHUNK)
        .map(|(i, y_i)| {
            *y_i = row_times(matrix, i, x);
            *y_i * x[i]
        })
        .sum()
}

/// `r = f − A x`; returns the row-form residual norm `‖r / scale‖`.
fn residual(matrix: SparseColMatRef<'_, usize, f64>, work: &mut Work) -> f64 {
    let (f, scale, x) = (&work.f, &work.scale, &work.x);
    work.r
        .par_iter_mut()
        .enumerate()
        .with_min_len(CHUNK)
        .map(|(i, r_i)| {
            *r_i = f[i] - row_times(matrix, i, x);
            let e = *r_i / scale[i];
            e * e
        })
        .sum::<f64>()
        .sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.par_iter().zip(b.par_iter()).with_min_len(CHUNK).map(|(a, b)| a * b).sum()
}

/// Whether a Krylov iteration has converged (`res ≤ tolerance ‖g‖`); an error when the
/// residual is not finite or `max_iterations` are used up.
fn converged(
    solver: &'static str,
    res: f64,
    norm_g: f64,
    tolerance: f64,
    iterations: usize,
    max_iterations: usize,
) -> Result<bool, PressureSolveError> {
    if res <= tolerance * norm_g {
        return Ok(true);
    }
    if !res.is_finite() {
        return Err(PressureSolveError::Breakdown { solver, iteration: iterations, reason: "non-finite residual" });
    }
    if iterations >= max_iterations {
        return Err(PressureSolveError::NotConverged {
            solver,
            iterations,
            relative_residual: res / norm_g,
            tolerance,
        });
    }
    Ok(false)
}

/// Jacobi-preconditioned conjugate gradient on the symmetric form from the guess in
/// `work.x`, until `‖(f − Kx)/V‖ ≤ tolerance ‖g‖`. Returns the iterations.
fn conjugate_gradient(
    matrix: SparseColMatRef<'_, usize, f64>,
    work: &mut Work,
    norm_g: f64,
    tolerance: f64,
    max_iterations: usize,
) -> Result<usize, PressureSolveError> {
    const SOLVER: &str = "conjugate_gradient";
    let target = tolerance * norm_g;
    let mut res = residual(matrix, work);
    let mut iterations = 0;
    loop {
        if converged(SOLVER, res, norm_g, tolerance, iterations, max_iterations)? {
            return Ok(iterations);
        }
        // (Re)start from the true residual in work.r.
        let mut rz: f64 = (&work.r, &mut work.z, &mut work.p, &work.diagonal)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|(r, z, p, d)| {
                *z = r / d;
                *p = *z;
                r * *z
            })
            .sum();
        loop {
            iterations += 1;
            let pq = product(matrix, &work.p, &mut work.v);
            if !(pq > 0.0 && pq.is_finite()) {
                return Err(PressureSolveError::Breakdown {
                    solver: SOLVER,
                    iteration: iterations,
                    reason: "p·Kp is not positive: the matrix is not positive semi-definite on the iterates",
                });
            }
            let alpha = rz / pq;
            let (squares, rz_new) =
                (&mut work.x, &mut work.r, &mut work.z, &work.p, &work.v, &work.scale, &work.diagonal)
                    .into_par_iter()
                    .with_min_len(CHUNK)
                    .map(|(x, r, z, p, q, s, d)| {
                        *x += alpha * p;
                        *r -= alpha * q;
                        *z = *r / d;
                        let e = *r / s;
                        (e * e, *r * *z)
                    })
                    .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
            if squares.sqrt() <= target || iterations >= max_iterations {
                res = residual(matrix, work);
                break;
            }
            let beta = rz_new / rz;
            rz = rz_new;
            (&mut work.p, &work.z).into_par_iter().with_min_len(CHUNK).for_each(|(p, z)| *p = z + beta * *p);
        }
    }
}

/// `x += c d`, `r −= c q` (a step along direction `d` whose image is `q`); returns the squared
/// norm of the scaled residual `r / scale`.
fn step_along(x: &mut [f64], r: &mut [f64], direction: &[f64], image: &[f64], scale: &[f64], c: f64) -> f64 {
    (x, r, direction, image, scale)
        .into_par_iter()
        .with_min_len(CHUNK)
        .map(|(x, r, d, q, s)| {
            *x += c * d;
            *r -= c * q;
            let e = *r / s;
            e * e
        })
        .sum()
}

/// Jacobi-preconditioned (right) BiCGStab on the row form from the guess in `work.x`, until
/// `‖g − N x‖ ≤ tolerance ‖g‖`. Returns the iterations (two products each).
fn bicgstab(
    matrix: SparseColMatRef<'_, usize, f64>,
    work: &mut Work,
    norm_g: f64,
    tolerance: f64,
    max_iterations: usize,
) -> Result<usize, PressureSolveError> {
    const SOLVER: &str = "bicgstab";
    let target = tolerance * norm_g;
    let mut res = residual(matrix, work);
    let mut iterations = 0;
    loop {
        if converged(SOLVER, res, norm_g, tolerance, iterations, max_iterations)? {
            return Ok(iterations);
        }
        // (Re)start: shadow residual r̂ = r.
        work.r_hat.copy_from_slice(&work.r);
        work.p.fill(0.0);
        work.v.fill(0.0);
        let (mut rho, mut alpha, mut omega) = (1.0, 1.0, 1.0);
        loop {
            iterations += 1;
            let rho_new = dot(&work.r_hat, &work.r);
            if rho_new == 0.0 || !rho_new.is_finite() {
                res = residual(matrix, work);
                break;
            }
            let beta = (rho_new / rho) * (alpha / omega);
            rho = rho_new;
            // p = r + β (p − ω v); y = p / d (in z).
            (&mut work.p, &mut work.z, &work.r, &work.v, &work.diagonal).into_par_iter().with_min_len(CHUNK).for_each(
                |(p, y, r, v, d)| {
                    *p = r + beta * (*p - omega * v);
                    *y = *p / d;
                },
            );
            product(matrix, &work.z, &mut work.v);
            let rv = dot(&work.r_hat, &work.v);
            if rv == 0.0 || !rv.is_finite() {
                res = residual(matrix, work);
                break;
            }
            alpha = rho / rv;
            // x += α y; s = r − α v (in r).
            let squares = step_along(&mut work.x, &mut work.r, &work.z, &work.v, &work.scale, alpha);
            if squares.sqrt() <= target {
                res = residual(matrix, work);
                break;
            }
            // z = s / d; t = N z; ω = (t·s)/(t·t).
            (&mut work.z, &work.r, &work.diagonal).into_par_iter().with_min_len(CHUNK).for_each(|(z, s, d)| *z = s / d);
            product(matrix, &work.z, &mut work.t);
            let (ts, tt) = (&work.t, &work.r)
                .into_par_iter()
                .with_min_len(CHUNK)
                .map(|(t, s)| (t * s, t * t))
                .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
            if tt == 0.0 || !tt.is_finite() {
                res = residual(matrix, work);
                break;
            }
            omega = ts / tt;
            let squares = step_along(&mut work.x, &mut work.r, &work.z, &work.t, &work.scale, omega);
            if squares.sqrt() <= target || iterations >= max_iterations || omega == 0.0 {
                res = residual(matrix, work);
                break;
            }
        }
    }
}

/// The direct solve: grounds the first row with an equation (its off-diagonal entries in row
/// and column set to zero, its right-hand side to zero), factors the symmetric positive
/// definite result by sparse Cholesky, solves, and restores the matrix. Returns 0 iterations.
fn direct(matrix: &mut SparseColMat<usize, f64>, work: &mut Work, rows: &[Row]) -> Result<usize, PressureSolveError> {
    let n = rows.len();
    let Some(ground) = rows.iter().position(|r| r.diagonal > 0.0) else {
        work.x.fill(0.0);
        return Ok(0);
    };
    work.grounded.clear();
    {
        let (symbolic, values) = matrix.parts_mut();
        let row_idx = symbolic.row_idx();
        for column in 0..n {
            for k in symbolic.col_range(column) {
                let row = row_idx[k];
                if row != column && (row == ground || column == ground) {
                    work.grounded.push((k, values[k]));
                    values[k] = 0.0;
                }
            }
        }
    }
    work.x.copy_from_slice(&work.f);
    work.x[ground] = 0.0;
    let factorisation = matrix.sp_cholesky(Side::Lower);
    {
        let (_, values) = matrix.parts_mut();
        for &(k, value) in &work.grounded {
            values[k] = value;
        }
    }
    let llt = factorisation.map_err(|e| PressureSolveError::Factorisation { message: e.to_string() })?;
    llt.solve_in_place(MatMut::from_column_major_slice_mut(&mut work.x, n, 1));
    Ok(0)
}
