//! Conjugate gradient and BiCGStab on the assembled matrix (see the module documentation of
//! [`crate::ppe`] for why they are written here).

use super::*;

/// Row `i` of the operator (column `i` of the stored transpose) times `x`.
#[inline(always)]
pub(super) fn row_times(matrix: SparseColMatRef<'_, usize, f64>, i: usize, x: &[f64]) -> f64 {
    let symbolic = matrix.symbolic();
    let range = symbolic.col_range(i);
    let (rows, values) = (&symbolic.row_idx()[range.clone()], &matrix.val()[range]);
    rows.iter().zip(values).map(|(&k, v)| v * x[k]).sum()
}

/// `y = A x`; returns `x · y`.
pub(super) fn product(matrix: SparseColMatRef<'_, usize, f64>, x: &[f64], y: &mut [f64]) -> f64 {
    y.par_iter_mut()
        .enumerate()
        .with_min_len(CHUNK)
        .map(|(i, y_i)| {
            *y_i = row_times(matrix, i, x);
            *y_i * x[i]
        })
        .sum_in_order()
}

/// `r = f − A x`; returns the row-form residual norm `‖r / scale‖`.
pub(super) fn residual(matrix: SparseColMatRef<'_, usize, f64>, work: &mut Work) -> f64 {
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
        .sum_in_order()
        .sqrt()
}

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.par_iter().zip(b.par_iter()).with_min_len(CHUNK).map(|(a, b)| a * b).sum_in_order()
}

/// Whether a Krylov iteration has converged (`res ≤ tolerance ‖g‖`); an error when the
/// residual is not finite or `max_iterations` are used up.
pub(super) fn converged(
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
pub(super) fn conjugate_gradient(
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
            .sum_in_order();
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
                    .reduce_in_order(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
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
pub(super) fn step_along(x: &mut [f64], r: &mut [f64], direction: &[f64], image: &[f64], scale: &[f64], c: f64) -> f64 {
    (x, r, direction, image, scale)
        .into_par_iter()
        .with_min_len(CHUNK)
        .map(|(x, r, d, q, s)| {
            *x += c * d;
            *r -= c * q;
            let e = *r / s;
            e * e
        })
        .sum_in_order()
}

/// Jacobi-preconditioned (right) BiCGStab on the row form from the guess in `work.x`, until
/// `‖g − N x‖ ≤ tolerance ‖g‖`. Returns the iterations (two products each).
pub(super) fn bicgstab(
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
                .reduce_in_order(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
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
