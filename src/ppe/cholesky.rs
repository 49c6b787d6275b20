//! The direct solve: sparse Cholesky (faer) of the grounded system.

use super::*;

/// The direct solve: grounds a singular system at its first row with an equation (its
/// off-diagonal entries in row and column set to zero, its right-hand side to zero), factors the
/// symmetric positive definite result by sparse Cholesky (the symbolic factorisation kept with
/// the pattern, the numeric factor and scratch memory in `work`), solves, and restores the
/// matrix. Returns 0 iterations.
pub(super) fn direct(
    pattern: &mut Pattern,
    values: &mut [f64],
    work: &mut Work,
    rows: &[Row],
    singular: bool,
) -> Result<usize, PressureSolveError> {
    let n = rows.len();
    let factorisation_error = |e: &dyn std::fmt::Display| PressureSolveError::Factorisation { message: e.to_string() };
    let symbolic = pattern.symbolic.as_ref();
    let cholesky = match &pattern.cholesky {
        Some(cholesky) => Arc::clone(cholesky),
        None => {
            let cholesky =
                factorize_symbolic_cholesky(symbolic, Side::Lower, SymmetricOrdering::Amd, Default::default())
                    .map_err(|e| factorisation_error(&e))?;
            let cholesky = Arc::new(cholesky);
            pattern.cholesky = Some(Arc::clone(&cholesky));
            cholesky
        }
    };
    work.x.copy_from_slice(&work.f);
    work.grounded.clear();
    if singular {
        let Some(ground) = rows.iter().position(|r| r.diagonal > 0.0) else {
            work.x.fill(0.0);
            return Ok(0);
        };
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
        work.x[ground] = 0.0;
    }
    let parallelism = faer::get_global_parallelism();
    let req = StackReq::any_of(&[
        cholesky.factorize_numeric_llt_scratch::<f64>(parallelism, Default::default()),
        cholesky.solve_in_place_scratch::<f64>(1, parallelism),
    ]);
    let CholeskyWork { factor, scratch } = &mut work.cholesky;
    factor.resize(cholesky.len_val(), 0.0);
    let buffer = scratch_for(scratch, req)?;
    let factorisation = cholesky.factorize_numeric_llt(
        factor,
        SparseColMatRef::new(symbolic, values),
        Side::Lower,
        LltRegularization::default(),
        parallelism,
        MemStack::new(buffer),
        Default::default(),
    );
    for &(k, value) in &work.grounded {
        values[k] = value;
    }
    let llt = factorisation.map_err(|e| factorisation_error(&e))?;
    let rhs = MatMut::from_column_major_slice_mut(&mut work.x, n, 1);
    llt.solve_in_place_with_conj(Conj::No, rhs, parallelism, MemStack::new(buffer));
    Ok(0)
}
