//! The pressure Poisson equation as a linear system: assembly on the neighbour list, and its
//! solvers (conjugate gradient, BiCGStab, sparse Cholesky), for the semi-implicit ISPH
//! ([`crate::schemes::semi_implicit_isph`]) and the Jacobi-lag measurement of the explicit one.
//! [`PpeSolver`] is the solver's parameters (with `Default`), [`SolveInfo`] what a solve did,
//! [`PressureSolveError`] why it failed.
//!
//! # Ghosts
//! A ghost's pressure is not an unknown: ghost `g` mirrors fluid source `s(g)` with
//! `p_g = p_s + c_g`, `c_g = ρ0 F · (x*_g − x*_s)` (the hydrostatic mirror of
//! [`crate::boundary::ghosts::GhostWalls::update_pressures`]). So a ghost neighbour contributes `A_ig`
//! to the coefficient of `p_{s(g)}` and `A_ig c_g` to the right-hand side; a particle's own
//! mirror (`s(g) = i`) cancels out of the matrix and leaves only `A_ig c_g`, the discrete
//! Neumann condition `∂p/∂n = ρ0 F · n`. A box's fixed ghost `k` interpolates its stencil,
//! `p_k = Σ_m w_m (p_m + ρ0 F · (x_k − x_m))` (Shepard weights `w_m`), so it contributes as a
//! mirror of each member `m` with weight `w_m`. That coupling is not reciprocal: with fixed
//! ghosts only the row form `N` is assembled (BiCGStab), and a system with no Dirichlet row
//! is refused, since its consistency condition is no longer `Σ_i V_i g_i = 0`.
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
//! so the scheme needs a closed or periodic domain ([`crate::world::World::closed`]) and
//! the fix below. Two parts:
//! 1. Consistency. `K p = V ∘ g` has a solution only if `Σ_i V_i g_i = 0`, the discrete form of
//!    "the net divergence of a closed domain is zero", which the SPH sums satisfy only
//!    approximately (the difference divergence is not antisymmetric in pairs; for ISPH_DI
//!    `Σ_j m_j W_ij` is not exactly `ρ0` even on a lattice). The right-hand side is made
//!    consistent by `g_i ← g_i − λ N_ii`, `λ = Σ_i V_i g_i / Σ_i V_i N_ii`. The explicit scheme
//!    makes a correction of the same kind implicitly: a Jacobi sweep (eq 22) followed by
//!    pinning the mean shifts every `p_i` by the same constant, and the fixed point of the
//!    pinned sweeps solves this system with the sweep's denominator `W_i = Σ_j A_ij` (own
//!    mirrors included) in place of `N_ii` ([`Consistency::Sweep`]). In a periodic box the two
//!    are the same, and this scheme is the limit of the explicit one as the number of sweeps
//!    grows; at walls they differ by `λ (W_i − N_ii)` in the rows with own mirrors (measured:
//!    6.5e-5 of the pressure on a 20 × 20 cavity, with a consistency change of 1.4e-3). (On a
//!    regular lattice `N_ii` is uniform and the change is the removal of the volume-weighted
//!    mean.) [`SolveInfo::consistency_change`] records its size.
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
//! A free-surface flow has the same null space on a smaller scale: a group of fluid
//! particles coupled to each other but to no known pressure (a fragment thrown into the air,
//! or a pair left on a wall, in which the detector flagged no particle) has a block of `N`
//! with zero row sums, and its own sources do not sum to zero, so no solution exists and
//! conjugate gradient breaks down on it (measured: the 2D dam break with shifting at
//! t = 1.07 s). Such a group is in the air, so its level is fixed the way a detected surface
//! fixes it: its most exposed particle (the smallest `Σ_j A_ij`: the fewest, farthest
//! neighbours) is grounded at `p = 0` and the rows are assembled again
//! ([`SolveInfo::grounded_groups`] counts them). A system with no surface particle at all is
//! the singular case above, not grounded.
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
//! # Assembly
//! [`PressureSystem`] holds the assembled system for this scheme, for the Jacobi-lag
//! measurement of the explicit one ([`crate::schemes::jacobi_lag`]) and for the PPE's
//! manufactured solution ([`crate::verification::DirichletPpe`], whose boundary particles hold
//! Dirichlet values instead of mirroring a source). One pass over the neighbour list assembles
//! the matrix and the right-hand side together. The sparsity pattern is built from the
//! neighbour list alone — every pair of the list, those in the skin beyond the kernel support
//! held as explicit zeros — so it and the symbolic Cholesky factorisation are reused, without
//! reallocation, until the list is rebuilt (every few steps to tens of steps); each step then
//! only rewrites the values in place.

mod cholesky;
mod krylov;

use cholesky::direct;
use krylov::{bicgstab, conjugate_gradient, residual, row_times};

use crate::boundary::ghosts::{FixedStencils, GhostWalls};
use crate::boundary::Coupling;
use crate::domain::Vector;
use crate::neighbours::NeighbourList;
use crate::operators::Sph;
use crate::parallel::InOrder;
use crate::particles::Flags;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymbolicCholesky, SymmetricOrdering};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Side};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use thiserror::Error;

/// Rows per rayon task in the assembly and the vector operations.
const CHUNK: usize = 512;

/// The relative residual above which a direct solve is reported as failed.
pub const DIRECT_TOLERANCE: f64 = 1e-8;

/// What one PPE solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveInfo {
    /// `"conjugate_gradient"`, `"bicgstab"` or `"direct"`.
    pub solver: &'static str,
    /// Unknowns (fluid particles).
    pub unknowns: usize,
    /// Stored entries of the assembled matrix: the pattern of the neighbour list, its pairs in
    /// the skin (beyond the kernel support) held as zeros.
    pub nonzeros: usize,
    /// Iterations (BiCGStab: two matrix products each; the direct solver: 0).
    pub iterations: usize,
    /// `‖g − N p‖/‖g‖` of the row form, recomputed after the solve (0 when `g = 0`).
    pub relative_residual: f64,
    /// The change made to the right-hand side to make it consistent, `‖λ N_ii‖/‖g‖` (see the
    /// module documentation): how far the discrete sources are from summing to zero.
    pub consistency_change: f64,
    /// Groups of fluid particles that no known pressure reached (fragments without a detected
    /// surface particle, in a flow with a surface elsewhere), each grounded at zero at its most
    /// exposed particle (see the module documentation).
    pub grounded_groups: usize,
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
    #[error("the PPE of particle {particle} has a non-finite {what}")]
    NonFinite { particle: usize, what: &'static str },
    #[error("{what} has {len} values where the PPE needs {expected}")]
    Length { what: &'static str, len: usize, expected: usize },
    #[error("ghost {ghost} mirrors particle {source_row}, which is not one of the PPE's {rows} rows")]
    GhostSource { ghost: usize, source_row: usize, rows: usize },
    #[error(
        "a box's fixed ghosts make the PPE non-symmetric (a ghost's interpolation is not reciprocal): \
         the symmetric form for conjugate gradient and Cholesky cannot be assembled; use bicgstab"
    )]
    FixedGhostsNotSymmetric,
    #[error(
        "no particle is on the free surface, so the PPE with a box's fixed ghosts is singular, and not \
         symmetric: its consistency condition is unknown and the solve would diverge"
    )]
    FixedGhostsWithoutSurface,
}

/// The source `B_i` of PPE row `i`, `∇²p_i = Σ_j A_ij (p_j − p_i) = B_i` [Pa/m²].
#[derive(Debug, Clone, Copy)]
pub enum PpeSource<'a, const D: usize> {
    /// ISPH_DF (eq 13): `B_i = (ρ0/Δt) ∇·u*_i`, the difference divergence of `velocity` (`u*`
    /// of every particle the list refers to [m/s]); `ρ0` [kg/m³], `Δt` [s].
    DivergenceFree { velocity: &'a [Vector<D>], rho0: f64, dt: f64 },
    /// ISPH_DI (eq 16): `B_i = (ρ0 − ρ*_i)/Δt²` with `ρ*_i` the density summation (eq 6, self
    /// term included) of `mass` [kg] at the list's positions.
    DensityInvariant { mass: &'a [f64], rho0: f64, dt: f64 },
    /// `B_i = values[i]` (a manufactured Laplacian).
    Given(&'a [f64]),
}

impl<'a, const D: usize> PpeSource<'a, D> {
    /// The semi-implicit scheme's source for `variant`.
    pub fn of_variant(variant: PpeVariant, velocity: &'a [Vector<D>], mass: &'a [f64], rho0: f64, dt: f64) -> Self {
        match variant {
            PpeVariant::DivergenceFree => PpeSource::DivergenceFree { velocity, rho0, dt },
            PpeVariant::DensityInvariant => PpeSource::DensityInvariant { mass, rho0, dt },
        }
    }
}

/// How the particles past the rows (index `j ≥ n`, `n` the rows of the neighbour list) enter
/// the PPE.
#[derive(Debug, Clone, Copy)]
pub enum PpeBoundary<'a, const D: usize> {
    /// Ghosts: particle `n + g` has the pressure its [`Coupling`] gives, a combination of row
    /// pressures and hydrostatic offsets (a box's fixed ghosts enter the row form only: their
    /// interpolation is not reciprocal). With `surface`, the rows flagged `FREE_SURFACE`
    /// there carry the dynamic condition `p_i = 0` (their unknowns move to the right-hand side
    /// of the other rows); without, no row is fixed and every constant is in the null space.
    Ghosts { coupling: Coupling<'a, D>, surface: Option<&'a [Flags]> },
    /// Fixed (Dirichlet) pressures: particle `n + b` holds `pressure[b]` [Pa].
    Dirichlet { pressure: &'a [f64] },
}

impl<'a, const D: usize> PpeBoundary<'a, D> {
    /// The mirrors of a scene's ghost walls (none in a periodic box), with the free-surface
    /// flags of the rows if the scene has a free surface.
    pub fn of_ghosts(ghosts: Option<&'a GhostWalls<D>>, surface: Option<&'a [Flags]>) -> Self {
        PpeBoundary::Ghosts { coupling: ghosts.map(GhostWalls::coupling).unwrap_or_default(), surface }
    }
}

/// The weights `w_i` of the consistency correction `g_i ← g_i − λ w_i` of a singular PPE.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Consistency {
    /// `w_i = N_ii` (the semi-implicit scheme's choice).
    Diagonal,
    /// `w_i = Σ_j A_ij` over every neighbour, a particle's own mirror included: the Jacobi
    /// sweep's denominator (eq 22). The solution pinned to a mean is then the fixed point of the
    /// explicit scheme's pinned sweeps; the two weights differ only at rows with own mirrors.
    Sweep,
}

/// The terms of one assembled row.
#[derive(Debug, Clone, Copy, Default)]
struct Row {
    /// `N_ii` [1/m²] (0: no neighbour, no equation).
    diagonal: f64,
    /// `Σ_j A_ij` over every neighbour, own mirror included [1/m²].
    sweep_diagonal: f64,
    /// `g_i` [Pa/m²].
    rhs: f64,
    /// Whether a known pressure (a surface particle, its mirror, a Dirichlet value) enters the
    /// row: `N_ii` then exceeds the sum of the row's off-diagonal magnitudes.
    anchored: bool,
}

/// The work arrays of [`PressureSystem::ground_unanchored_groups`] (sized once).
#[derive(Debug, Clone, Default)]
struct Groups {
    /// Union-find parent of each row.
    parent: Vec<u32>,
    /// Per group root: whether a member is anchored, and the member with the smallest
    /// `Σ_j A_ij` (the fewest, farthest neighbours: the most exposed).
    anchored: Vec<bool>,
    exposed: Vec<u32>,
}

impl Groups {
    /// The root of `i`'s group (path halving).
    fn root(&mut self, mut i: u32) -> u32 {
        while self.parent[i as usize] != i {
            let grandparent = self.parent[self.parent[i as usize] as usize];
            self.parent[i as usize] = grandparent;
            i = grandparent;
        }
        i
    }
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
    cholesky: CholeskyWork,
}

/// The numeric Cholesky factor and faer's scratch memory, kept between direct solves (a clone
/// starts without the scratch, which is allocated again on first use).
#[derive(Default)]
struct CholeskyWork {
    factor: Vec<f64>,
    /// The scratch memory and the layout it was allocated for.
    scratch: Option<(StackReq, MemBuffer)>,
}

impl Clone for CholeskyWork {
    fn clone(&self) -> Self {
        Self { factor: self.factor.clone(), scratch: None }
    }
}

impl std::fmt::Debug for CholeskyWork {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CholeskyWork")
            .field("factor_len", &self.factor.len())
            .field("scratch", &self.scratch.as_ref().map(|(req, _)| req))
            .finish()
    }
}

/// The scratch memory of `slot`, (re)allocated when the layout `req` changes.
fn scratch_for(slot: &mut Option<(StackReq, MemBuffer)>, req: StackReq) -> Result<&mut MemBuffer, PressureSolveError> {
    if !matches!(slot, Some((held, _)) if *held == req) {
        let buffer =
            MemBuffer::try_new(req).map_err(|e| PressureSolveError::Factorisation { message: e.to_string() })?;
        *slot = Some((req, buffer));
    }
    match slot {
        Some((_, buffer)) => Ok(buffer),
        None => unreachable!("the scratch was just allocated"),
    }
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

/// The sparsity pattern of the matrix: one column per row of the operator (the transpose is
/// stored), holding the diagonal and a slot for each distinct column its neighbour-list
/// entries map to; built from the list alone, so it holds while the list is unchanged.
#[derive(Debug, Clone)]
struct Pattern {
    /// The list, ghost sources, fixed ghosts' stencils and boundary kind it was built for.
    list: NeighbourList,
    sources: Vec<u32>,
    stencil_offsets: Vec<usize>,
    stencil_members: Vec<u32>,
    dirichlet: bool,
    symbolic: SymbolicSparseColMat<usize>,
    /// Index in the values of each row's diagonal entry.
    diagonal_slots: Vec<usize>,
    /// The symbolic Cholesky factorisation of the pattern (AMD ordering), once a direct solve
    /// asked for it.
    cholesky: Option<Arc<SymbolicCholesky<usize>>>,
}

impl Pattern {
    fn new(list: &NeighbourList, sources: &[u32], fixed: FixedStencils<'_>, dirichlet: bool) -> Self {
        let n = list.len();
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(n + list.pair_count());
        let mut diagonal_slots = Vec::with_capacity(n);
        col_ptr.push(0);
        for i in 0..n {
            let start = row_idx.len();
            row_idx.push(i);
            for &j in list.of(i) {
                let j = j as usize;
                match j.checked_sub(n) {
                    None => row_idx.push(j),
                    Some(_) if dirichlet => {}
                    Some(g) if g < sources.len() => row_idx.push(sources[g] as usize),
                    Some(g) => row_idx.extend(fixed.of(g - sources.len()).0.iter().map(|&m| m as usize)),
                }
            }
            row_idx[start..].sort_unstable();
            let mut kept = start + 1;
            for k in start + 1..row_idx.len() {
                if row_idx[k] != row_idx[kept - 1] {
                    row_idx[kept] = row_idx[k];
                    kept += 1;
                }
            }
            row_idx.truncate(kept);
            diagonal_slots.push(start + row_idx[start..].partition_point(|&k| k < i));
            col_ptr.push(row_idx.len());
        }
        Self {
            list: list.clone(),
            sources: sources.to_vec(),
            stencil_offsets: fixed.offsets.to_vec(),
            stencil_members: fixed.members.to_vec(),
            dirichlet,
            symbolic: SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx),
            diagonal_slots,
            cholesky: None,
        }
    }

    fn matches(&self, list: &NeighbourList, sources: &[u32], fixed: FixedStencils<'_>, dirichlet: bool) -> bool {
        self.dirichlet == dirichlet
            && self.sources == sources
            && self.stencil_offsets == fixed.offsets
            && self.stencil_members == fixed.members
            && self.list == *list
    }
}

/// An assembled PPE, the linear system of the module documentation, with its work arrays.
///
/// [`PressureSystem::assemble`] builds it from Morris' Laplacian (eq 9) at the positions of an
/// [`Sph`] context, one row per row of its neighbour list, in one pass that computes the matrix
/// and the right-hand side together; [`PressureSystem::make_consistent`] fixes a singular
/// system's right-hand side; [`PressureSystem::solve`] solves it. The sparsity pattern (and the
/// symbolic Cholesky factorisation) is kept while the neighbour list and ghost sources are
/// unchanged, and every work array (the numeric factor and faer's scratch memory included)
/// between solves, so a step allocates nothing until the list is rebuilt.
#[derive(Debug, Clone, Default)]
pub struct PressureSystem {
    pattern: Option<Pattern>,
    /// The stored matrix values, in the pattern's order.
    values: Vec<f64>,
    rows: Vec<Row>,
    /// Volumes `V_i` of the rows [m³].
    volume: Vec<f64>,
    /// Whether the stored form is `K = diag(V) N` (symmetric) rather than `N`.
    symmetric: bool,
    /// Whether no row is fixed by a Dirichlet neighbour (constants in the null space).
    singular: bool,
    /// Rows whose pressure is fixed at zero because their group had no known pressure.
    grounded: Vec<bool>,
    /// How many groups were grounded in the last assembly.
    grounded_groups: usize,
    groups: Groups,
    work: Work,
}

impl PressureSystem {
    pub fn new() -> Self {
        Self::default()
    }

    /// Assembles the PPE at the positions of `sph` for its list's rows `0..n`: the matrix (the
    /// symmetric form `K = diag(V) N` when `symmetric`, else the row form `N`) and each row's
    /// `N_ii`, `Σ_j A_ij` and `g_i = Σ_{j ≥ n} A_ij c_j − B_i` (`c_j` the hydrostatic mirror
    /// offset or the Dirichlet value). A row without a neighbour has no equation (`p_i = 0`).
    pub fn assemble<const D: usize>(
        &mut self,
        sph: &Sph<'_, D>,
        source: PpeSource<'_, D>,
        boundary: PpeBoundary<'_, D>,
        symmetric: bool,
    ) -> Result<(), PressureSolveError> {
        let (n, all) = (sph.neighbours.len(), sph.position.len());
        let lengths = [
            match source {
                PpeSource::DivergenceFree { velocity, .. } => ("the velocity", velocity.len(), all),
                PpeSource::DensityInvariant { mass, .. } => ("the mass", mass.len(), all),
                PpeSource::Given(values) => ("the source", values.len(), n),
            },
            match boundary {
                PpeBoundary::Ghosts { coupling, .. } => {
                    ("the rows, ghost sources and fixed ghosts", n + coupling.len(), all)
                }
                PpeBoundary::Dirichlet { pressure } => ("the rows and Dirichlet pressures", n + pressure.len(), all),
            },
            ("the volume", sph.volume.len(), all),
        ];
        for (what, len, expected) in lengths {
            if len != expected {
                return Err(PressureSolveError::Length { what, len, expected });
            }
        }
        if let PpeBoundary::Ghosts { surface: Some(flags), .. } = boundary {
            if flags.len() < n {
                return Err(PressureSolveError::Length {
                    what: "the free-surface flags",
                    len: flags.len(),
                    expected: n,
                });
            }
        }
        if let PpeBoundary::Ghosts { coupling: Coupling { mirror_sources: sources, fixed, .. }, .. } = boundary {
            if let Some(ghost) = sources.iter().position(|&s| s as usize >= n) {
                return Err(PressureSolveError::GhostSource { ghost, source_row: sources[ghost] as usize, rows: n });
            }
            if let Some(k) = (0..fixed.len()).find(|&k| fixed.of(k).0.iter().any(|&m| m as usize >= n)) {
                let source_row = fixed.of(k).0.iter().map(|&m| m as usize).find(|&m| m >= n).unwrap_or(n);
                return Err(PressureSolveError::GhostSource { ghost: sources.len() + k, source_row, rows: n });
            }
            if symmetric && !fixed.is_empty() {
                return Err(PressureSolveError::FixedGhostsNotSymmetric);
            }
        }
        let (sources, fixed, dirichlet) = match boundary {
            PpeBoundary::Ghosts { coupling, .. } => (coupling.mirror_sources, coupling.fixed, false),
            PpeBoundary::Dirichlet { .. } => (&[][..], FixedStencils::default(), true),
        };
        if !self.pattern.as_ref().is_some_and(|p| p.matches(sph.neighbours, sources, fixed, dirichlet)) {
            self.pattern = Some(Pattern::new(sph.neighbours, sources, fixed, dirichlet));
        }
        let Some(pattern) = &self.pattern else { unreachable!("the pattern was just built") };
        self.values.resize(pattern.symbolic.row_idx().len(), 0.0);
        self.rows.resize(n, Row::default());
        self.volume.clear();
        self.volume.extend_from_slice(&sph.volume[..n]);
        self.symmetric = symmetric;
        let surface = surface_of(boundary);
        let on_surface = |k: usize| surface.is_some_and(|flags| flags[k].contains(Flags::FREE_SURFACE));
        self.singular = !dirichlet && !(0..n).any(on_surface);
        if self.singular && !fixed.is_empty() {
            return Err(PressureSolveError::FixedGhostsWithoutSurface);
        }

        self.grounded.clear();
        self.grounded.resize(n, false);
        let Self { pattern, values, rows, grounded, .. } = self;
        let Some(pattern) = pattern.as_ref() else { unreachable!("the pattern was just built") };
        fill_rows(pattern, values, rows, grounded, sph, source, boundary, symmetric);
        // A group of rows that no known pressure reaches (a fragment the detector left without
        // a surface particle, in a flow that has one elsewhere) is singular on its own, and
        // the global consistency fix cannot reach it: its level is fixed at zero at its most
        // exposed particle, and the rows are filled again.
        self.grounded_groups = if self.singular { 0 } else { self.ground_unanchored_groups() };
        if self.grounded_groups > 0 {
            let Self { pattern, values, rows, grounded, .. } = self;
            let Some(pattern) = pattern.as_ref() else { unreachable!("the pattern was just built") };
            fill_rows(pattern, values, rows, grounded, sph, source, boundary, symmetric);
        }
        match self.rows.par_iter().position_first(|row| !row.rhs.is_finite()) {
            Some(particle) => Err(PressureSolveError::NonFinite { particle, what: "right-hand side" }),
            None => Ok(()),
        }
    }

    /// Number of rows (unknowns).
    pub fn rows(&self) -> usize {
        self.rows.len()
    }

    /// Stored entries of the matrix.
    pub fn nonzeros(&self) -> usize {
        self.values.len()
    }

    /// Whether no row is fixed by a Dirichlet value (every constant is in the null space).
    pub fn singular(&self) -> bool {
        self.singular
    }

    /// How many groups of rows that no known pressure reached the last assembly grounded.
    pub fn grounded_groups(&self) -> usize {
        self.grounded_groups
    }

    /// Finds the groups of coupled rows (rows with an equation, linked by a nonzero
    /// off-diagonal entry) that no known pressure enters, and marks in `grounded` the most
    /// exposed row of each (the smallest `Σ_j A_ij`); returns how many there were. Such a
    /// group's block of `N` has zero row sums: it is singular, and a Krylov solver breaks down
    /// on it unless its own sources happen to sum to zero.
    fn ground_unanchored_groups(&mut self) -> usize {
        let Some(pattern) = &self.pattern else { return 0 };
        let symbolic = pattern.symbolic.as_ref();
        let (col_ptr, row_idx) = (symbolic.col_ptr(), symbolic.row_idx());
        let (rows, values, groups) = (&self.rows, &self.values, &mut self.groups);
        let n = rows.len();
        groups.parent.clear();
        groups.parent.extend(0..n as u32);
        let has_equation = |i: usize| rows[i].diagonal > 0.0;
        for i in (0..n).filter(|&i| has_equation(i)) {
            for slot in col_ptr[i]..col_ptr[i + 1] {
                let k = row_idx[slot];
                if k != i && values[slot] != 0.0 && has_equation(k) {
                    let (a, b) = (groups.root(i as u32), groups.root(k as u32));
                    if a != b {
                        groups.parent[a.max(b) as usize] = a.min(b);
                    }
                }
            }
        }
        groups.anchored.clear();
        groups.anchored.resize(n, false);
        groups.exposed.clear();
        groups.exposed.resize(n, u32::MAX);
        for i in (0..n).filter(|&i| has_equation(i)) {
            let root = groups.root(i as u32) as usize;
            groups.anchored[root] |= rows[i].anchored;
            let best = groups.exposed[root];
            if best == u32::MAX || rows[i].sweep_diagonal < rows[best as usize].sweep_diagonal {
                groups.exposed[root] = i as u32;
            }
        }
        let mut grounded = 0;
        for root in (0..n).filter(|&i| has_equation(i) && groups.parent[i] == i as u32) {
            if !groups.anchored[root] {
                self.grounded[groups.exposed[root] as usize] = true;
                grounded += 1;
            }
        }
        grounded
    }

    /// Makes the right-hand side of a singular system consistent (`Σ_i V_i g_i = 0`) by
    /// `g_i ← g_i − λ w_i`, `λ = Σ_i V_i g_i / Σ_i V_i w_i`; returns `‖λ w‖/‖g‖` (0 for a
    /// Dirichlet system, which needs no correction).
    pub fn make_consistent(&mut self, consistency: Consistency) -> f64 {
        if !self.singular {
            return 0.0;
        }
        let weight_of = |row: &Row| match consistency {
            Consistency::Diagonal => row.diagonal,
            Consistency::Sweep => row.sweep_diagonal,
        };
        let (weighted, weight, squares) = self
            .rows
            .par_iter()
            .zip(self.volume.par_iter())
            .with_min_len(CHUNK)
            .map(|(row, v)| (row.rhs * v, weight_of(row) * v, row.rhs * row.rhs))
            .reduce_in_order(|| (0.0, 0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
        let lambda = if weight > 0.0 { weighted / weight } else { 0.0 };
        let change: f64 = self
            .rows
            .par_iter_mut()
            .with_min_len(CHUNK)
            .map(|row| {
                let shift = lambda * weight_of(row);
                row.rhs -= shift;
                shift * shift
            })
            .sum_in_order();
        if squares > 0.0 {
            (change / squares).sqrt()
        } else {
            0.0
        }
    }

    /// `‖g‖` of the row form [Pa/m²].
    pub fn rhs_norm(&self) -> f64 {
        self.rows.par_iter().with_min_len(CHUNK).map(|row| row.rhs * row.rhs).sum_in_order().sqrt()
    }

    fn matrix(&self) -> Option<SparseColMatRef<'_, usize, f64>> {
        self.pattern.as_ref().map(|p| SparseColMatRef::new(p.symbolic.as_ref(), &self.values))
    }

    fn check_length(&self, what: &'static str, len: usize) -> Result<(), PressureSolveError> {
        if len == self.rows.len() {
            Ok(())
        } else {
            Err(PressureSolveError::Length { what, len, expected: self.rows.len() })
        }
    }

    /// Solves the assembled system with `solver` from `guess` (Krylov solvers; the direct one
    /// grounds a singular system at its first row with an equation, see the module
    /// documentation); the solution is [`PressureSystem::solution`]. A singular system must
    /// have been made consistent. Returns the iterations and the relative residual of the row
    /// form, recomputed after the solve.
    pub fn solve(&mut self, solver: &PpeSolver, guess: &[f64]) -> Result<(usize, f64), PressureSolveError> {
        self.check_length("the initial guess", guess.len())?;
        let n = self.rows.len();
        let norm_g = self.rhs_norm();
        let (rows, volume, symmetric) = (&self.rows, &self.volume, self.symmetric);
        let work = &mut self.work;
        work.size(n);
        for (i, row) in rows.iter().enumerate() {
            let scale = if symmetric { volume[i] } else { 1.0 };
            work.scale[i] = scale;
            work.f[i] = scale * row.rhs;
        }
        work.x.copy_from_slice(guess);
        // A row without an equation (no neighbour, or a free-surface particle) is decoupled
        // from the others: started at its value 0 it stays there exactly.
        for (x, row) in work.x.iter_mut().zip(rows) {
            if row.diagonal == 0.0 {
                *x = 0.0;
            }
        }
        let Some(pattern) = &mut self.pattern else {
            return Ok((0, 0.0));
        };
        for (d, &slot) in work.diagonal.iter_mut().zip(&pattern.diagonal_slots) {
            *d = self.values[slot];
        }
        let (iterations, relative_residual) = if norm_g == 0.0 {
            // No source at all (a fluid at rest without body force): p is any constant.
            work.x.fill(0.0);
            (0, 0.0)
        } else {
            let iterations = match *solver {
                PpeSolver::ConjugateGradient { tolerance, max_iterations } => {
                    let matrix = SparseColMatRef::new(pattern.symbolic.as_ref(), &self.values);
                    conjugate_gradient(matrix, work, norm_g, tolerance, max_iterations)?
                }
                PpeSolver::BiCgStab { tolerance, max_iterations } => {
                    let matrix = SparseColMatRef::new(pattern.symbolic.as_ref(), &self.values);
                    bicgstab(matrix, work, norm_g, tolerance, max_iterations)?
                }
                PpeSolver::Direct => direct(pattern, &mut self.values, work, rows, self.singular)?,
            };
            let matrix = SparseColMatRef::new(pattern.symbolic.as_ref(), &self.values);
            let relative_residual = residual(matrix, work) / norm_g;
            if matches!(solver, PpeSolver::Direct)
                && (relative_residual.is_nan() || relative_residual > DIRECT_TOLERANCE)
            {
                return Err(PressureSolveError::Inaccurate { relative_residual });
            }
            (iterations, relative_residual)
        };
        if let Some(i) = work.x.iter().position(|x| !x.is_finite()) {
            return Err(PressureSolveError::NonFinite { particle: i, what: "pressure" });
        }
        Ok((iterations, relative_residual))
    }

    /// The solution of the last [`PressureSystem::solve`] [Pa].
    pub fn solution(&self) -> &[f64] {
        &self.work.x[..self.rows.len().min(self.work.x.len())]
    }

    /// `‖g − N p‖/‖g‖` of the row form for the row pressures `pressure` [Pa] (0 when `g = 0`).
    pub fn relative_residual(&self, pressure: &[f64]) -> Result<f64, PressureSolveError> {
        self.check_length("the pressure", pressure.len())?;
        let norm_g = self.rhs_norm();
        let Some(matrix) = self.matrix() else { return Ok(0.0) };
        if norm_g == 0.0 {
            return Ok(0.0);
        }
        let squares: f64 = self
            .rows
            .par_iter()
            .enumerate()
            .with_min_len(CHUNK)
            .map(|(i, row)| {
                let scale = if self.symmetric { self.volume[i] } else { 1.0 };
                let e = row.rhs - row_times(matrix, i, pressure) / scale;
                e * e
            })
            .sum_in_order();
        Ok(squares.sqrt() / norm_g)
    }

    /// One Jacobi sweep (eq 21) of the assembled system from `pressure` into `out`:
    /// `out_i = p_i + (g_i − (N p)_i) / Σ_j A_ij`, the denominator of eq 22 (own mirror
    /// included), so that on the scheme's PPE this is the explicit scheme's sweep
    /// ([`crate::schemes::explicit_isph::jacobi_sweep`]) up to a constant. A row without an
    /// equation gets zero.
    pub fn jacobi_sweep(&self, pressure: &[f64], out: &mut [f64]) -> Result<(), PressureSolveError> {
        self.check_length("the pressure", pressure.len())?;
        self.check_length("the output", out.len())?;
        let Some(matrix) = self.matrix() else { return Ok(()) };
        out.par_iter_mut().zip(self.rows.par_iter()).enumerate().with_min_len(CHUNK).for_each(|(i, (out, row))| {
            let scale = if self.symmetric { self.volume[i] } else { 1.0 };
            *out = if row.sweep_diagonal > 0.0 {
                pressure[i] + (row.rhs - row_times(matrix, i, pressure) / scale) / row.sweep_diagonal
            } else {
                0.0
            };
        });
        Ok(())
    }
}

/// The free-surface flags of `boundary`'s rows, if it has them.
fn surface_of<'a, const D: usize>(boundary: PpeBoundary<'a, D>) -> Option<&'a [Flags]> {
    match boundary {
        PpeBoundary::Ghosts { surface, .. } => surface,
        PpeBoundary::Dirichlet { .. } => None,
    }
}

/// Fills the matrix values and the rows of [`PressureSystem::assemble`] on `pattern`: the
/// pressure of a row flagged on the free surface, or `grounded`, is known (zero).
#[allow(clippy::too_many_arguments)]
fn fill_rows<const D: usize>(
    pattern: &Pattern,
    values: &mut [f64],
    rows: &mut [Row],
    grounded: &[bool],
    sph: &Sph<'_, D>,
    source: PpeSource<'_, D>,
    boundary: PpeBoundary<'_, D>,
    symmetric: bool,
) {
    let symbolic = pattern.symbolic.as_ref();
    let (col_ptr, row_idx) = (symbolic.col_ptr(), symbolic.row_idx());
    let n = rows.len();
    let surface = surface_of(boundary);
    let pressure_known = |k: usize| grounded[k] || surface.is_some_and(|flags| flags[k].contains(Flags::FREE_SURFACE));
    let (position, volume) = (sph.position, sph.volume);
    let self_weight = sph.kernel.value(0.0);
    // A row without an equation keeps a diagonal of the Laplacian's scale.
    let isolated = 1.0 / (sph.kernel.h() * sph.kernel.h());
    let diagonal_slots = &pattern.diagonal_slots;
    let visit = |i: usize, values: &mut [f64], row: &mut Row| {
        let columns = &row_idx[col_ptr[i]..col_ptr[i + 1]];
        let scale = if symmetric { volume[i] } else { 1.0 };
        let u_i = match source {
            PpeSource::DivergenceFree { velocity, .. } => velocity[i],
            _ => Vector::<D>::zeros(),
        };
        values.fill(0.0);
        if pressure_known(i) {
            values[diagonal_slots[i] - col_ptr[i]] = scale * isolated;
            *row = Row::default();
            return;
        }
        let (mut diagonal, mut sweep_diagonal, mut sum, mut known) = (0.0, 0.0, 0.0, 0.0);
        let mut anchored = false;
        sph.for_each_neighbour(i, |j, r_ij, w, f| {
            let a = -2.0 * volume[j] * f;
            sweep_diagonal += a;
            sum += match source {
                PpeSource::DivergenceFree { velocity, .. } => volume[j] * f * (velocity[j] - u_i).dot(&r_ij),
                PpeSource::DensityInvariant { mass, .. } => mass[j] * w,
                PpeSource::Given(_) => 0.0,
            };
            let column = if j < n {
                Some(j)
            } else {
                match boundary {
                    PpeBoundary::Ghosts { coupling, .. } if j - n >= coupling.mirror_sources.len() => {
                        // A fixed ghost: `A_ij (Σ_m w_m (p_m + c_m) − p_i)`, each member
                        // `m` taken as a mirror source of weight `w_m`.
                        diagonal += a;
                        let (members, weights) = coupling.fixed.of(j - n - coupling.mirror_sources.len());
                        for (&m, &weight) in members.iter().zip(weights) {
                            let (m, aw) = (m as usize, a * weight);
                            if coupling.hydrostatic.is_some() {
                                known += aw * coupling.offset(&position[j], &position[m]);
                            }
                            if m == i {
                                diagonal -= aw;
                            } else if pressure_known(m) {
                                anchored |= aw > 0.0;
                            } else {
                                let slot = columns.binary_search(&m).expect("the pattern holds every stencil member");
                                values[slot] -= scale * aw;
                            }
                        }
                        return;
                    }
                    PpeBoundary::Ghosts { coupling, .. } => {
                        let s = coupling.mirror_sources[j - n] as usize;
                        if coupling.hydrostatic.is_some() {
                            known += a * coupling.offset(&position[j], &position[s]);
                        }
                        Some(s)
                    }
                    PpeBoundary::Dirichlet { pressure } => {
                        known += a * pressure[j - n];
                        None
                    }
                }
            };
            match column {
                // A particle's own mirror cancels out of its row.
                Some(k) if k == i => {}
                // A surface or grounded particle's pressure is known (zero; its mirror's is the
                // hydrostatic offset, already in `known`).
                Some(k) if pressure_known(k) => {
                    diagonal += a;
                    anchored |= a > 0.0;
                }
                Some(k) => {
                    diagonal += a;
                    let slot = columns.binary_search(&k).expect("the pattern holds every column of the list");
                    values[slot] -= scale * a;
                }
                None => {
                    diagonal += a;
                    anchored |= a > 0.0;
                }
            }
        });
        let b = match source {
            PpeSource::DivergenceFree { rho0, dt, .. } => rho0 / dt * sum,
            PpeSource::DensityInvariant { mass, rho0, dt } => (rho0 - (sum + mass[i] * self_weight)) / (dt * dt),
            PpeSource::Given(values) => values[i],
        };
        let slot = diagonal_slots[i] - col_ptr[i];
        if diagonal > 0.0 {
            values[slot] = scale * diagonal;
            *row = Row { diagonal, sweep_diagonal, rhs: known - b, anchored };
        } else {
            values[slot] = scale * isolated;
            *row = Row::default();
        }
    };
    assemble_rows(0, col_ptr, values, rows, &visit);
}

/// Runs `visit(i, values of column i, row)` for every row, in parallel by halving.
fn assemble_rows<F>(start: usize, col_ptr: &[usize], values: &mut [f64], rows: &mut [Row], visit: &F)
where
    F: Fn(usize, &mut [f64], &mut Row) + Sync,
{
    if rows.len() <= CHUNK {
        let mut rest = values;
        for (k, row) in rows.iter_mut().enumerate() {
            let i = start + k;
            let (mine, tail) = std::mem::take(&mut rest).split_at_mut(col_ptr[i + 1] - col_ptr[i]);
            visit(i, mine, row);
            rest = tail;
        }
    } else {
        let mid = rows.len() / 2;
        let (rows_a, rows_b) = rows.split_at_mut(mid);
        let (values_a, values_b) = values.split_at_mut(col_ptr[start + mid] - col_ptr[start]);
        rayon::join(
            || assemble_rows(start, col_ptr, values_a, rows_a, visit),
            || assemble_rows(start + mid, col_ptr, values_b, rows_b, visit),
        );
    }
}

/// The solver's name as a scene writes it.
pub fn solver_name(solver: &PpeSolver) -> &'static str {
    match solver {
        PpeSolver::ConjugateGradient { .. } => "conjugate_gradient",
        PpeSolver::BiCgStab { .. } => "bicgstab",
        PpeSolver::Direct => "direct",
    }
}

/// The pressure Poisson equation of the semi-implicit scheme (section 4).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PpeVariant {
    /// ISPH_DF, eq 13: the source is the divergence of the predicted velocity.
    #[default]
    DivergenceFree,
    /// ISPH_DI, eq 16: the source is the density deviation `ρ0 − ρ*` at the predicted positions.
    DensityInvariant,
}

/// The linear solver of the semi-implicit PPE.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PpeSolver {
    /// Jacobi-preconditioned conjugate gradient on the symmetric (volume-scaled) form, started
    /// from `p^n`; stops when `‖b − Ap‖/‖b‖ ≤ tolerance`.
    ConjugateGradient {
        #[serde(default = "default_tolerance")]
        tolerance: f64,
        #[serde(default = "default_max_iterations")]
        max_iterations: usize,
    },
    /// Jacobi-preconditioned BiCGStab on the non-symmetric (row) form, started from `p^n`.
    #[serde(rename = "bicgstab")]
    BiCgStab {
        #[serde(default = "default_tolerance")]
        tolerance: f64,
        #[serde(default = "default_max_iterations")]
        max_iterations: usize,
    },
    /// Sparse Cholesky factorisation: the exact reference.
    Direct,
}

fn default_tolerance() -> f64 {
    1e-8
}

fn default_max_iterations() -> usize {
    5000
}

impl PpeSolver {
    /// BiCGStab with the default tolerance and iteration limit (the solver a scene with a box
    /// needs).
    pub fn bicgstab() -> Self {
        PpeSolver::BiCgStab { tolerance: default_tolerance(), max_iterations: default_max_iterations() }
    }
}

impl Default for PpeSolver {
    fn default() -> Self {
        PpeSolver::ConjugateGradient { tolerance: default_tolerance(), max_iterations: default_max_iterations() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::kernel::{Kernel, KernelKind};
    use crate::neighbours::brute_force;

    fn boundary(flags: &[Flags]) -> PpeBoundary<'_, 2> {
        PpeBoundary::Ghosts { coupling: Coupling::default(), surface: Some(flags) }
    }

    /// A 6 × 6 block whose top row is on the free surface, and a 2 × 2 fragment 0.5 m away
    /// that the detector left unflagged, with a source of nonzero sum on the fragment: its
    /// block of the PPE is singular and inconsistent, so no solver could meet a tolerance on it
    /// (conjugate gradient broke down on such a fragment at t = 1.07 s of a 2D dam break).
    /// Grounded at its most exposed particle it is solved, to the tolerance, with `p = 0`
    /// there; flagging one fragment particle instead leaves nothing to ground.
    #[test]
    fn a_fragment_without_a_surface_particle_is_grounded_and_solved() {
        let dx = 0.1;
        let domain = Domain::<2>::new(Vector::<2>::zeros(), Vector::<2>::repeat(2.0), [false; 2]).unwrap();
        let kernel = Kernel::<2>::new(KernelKind::CubicSpline, 1.3 * dx).unwrap();
        let mut position: Vec<Vector<2>> =
            (0..36).map(|k| Vector::<2>::new(0.05 + dx * (k % 6) as f64, 0.05 + dx * (k / 6) as f64)).collect();
        // The fragment: a 2 × 2 square with one corner pulled out, so one particle is the
        // most exposed.
        position.extend([[1.2, 0.3], [1.3, 0.3], [1.2, 0.4], [1.33, 0.43]].map(|[x, y]| Vector::<2>::new(x, y)));
        let n = position.len();
        let volume = vec![dx * dx; n];
        let neighbours = brute_force(&domain, &position, n, kernel.support());
        let sph =
            Sph { domain: &domain, kernel: &kernel, neighbours: &neighbours, position: &position, volume: &volume };
        let source: Vec<f64> = (0..n).map(|i| 1.0e4 * (1.0 + (i % 3) as f64)).collect();
        let solver = PpeSolver::ConjugateGradient { tolerance: 1e-10, max_iterations: 1000 };

        let mut flags = vec![Flags::empty(); n];
        flags[30..36].iter_mut().for_each(|f| f.insert(Flags::FREE_SURFACE));
        let mut system = PressureSystem::new();
        system.assemble(&sph, PpeSource::Given(&source), boundary(&flags), true).unwrap();
        assert!(!system.singular());
        assert_eq!(system.grounded_groups(), 1);
        let (_, residual) = system.solve(&solver, &vec![0.0; n]).unwrap();
        assert!(residual < 1e-10, "relative residual {residual:e}");
        let fragment = &system.solution()[36..];
        assert_eq!(fragment[3], 0.0, "the pulled-out corner is the most exposed: {fragment:?}");
        assert!(fragment[..3].iter().all(|p| *p != 0.0), "{fragment:?}");
        assert!(system.solution()[30..36].iter().all(|p| *p == 0.0), "the surface row holds p = 0");

        flags[36].insert(Flags::FREE_SURFACE);
        system.assemble(&sph, PpeSource::Given(&source), boundary(&flags), true).unwrap();
        assert_eq!(system.grounded_groups(), 0);
        let (_, residual) = system.solve(&solver, &vec![0.0; n]).unwrap();
        assert!(residual < 1e-10, "relative residual {residual:e}");
    }
}
