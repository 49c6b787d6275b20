//! # exisph-analysis
//!
//! Post-processing for the exisph SPH study drivers: error norms, convergence-order fits,
//! Richardson extrapolation, result tables and charts. The crate works on plain series and
//! fields (`&[f64]`, `&[[f64; N]]`, named columns) and knows nothing about particles or the
//! solver.
//!
//! * [`norms`]: L1 / L2 / L∞ error norms (mean, RMS, max), weighted and relative, for scalar
//!   and vector fields.
//! * [`convergence`]: least-squares order fits with standard errors and Student-t confidence
//!   intervals, pairwise orders, Richardson extrapolation and Roache's grid-convergence index.
//! * [`table`]: tables written as CSV and GitHub Markdown.
//! * [`signal`]: moving averages, peaks and high-pass noise of time series.
//! * [`plot`]: log–log convergence charts, line charts and scatter charts, each written as PNG
//!   and SVG with an embedded font.
//!
//! Bad input (mismatched lengths, NaN, too few points, non-positive values where a logarithm
//! is taken, I/O failures, …) is reported as an [`AnalysisError`]; nothing here panics on it.
//!
//! ```
//! use exisph_analysis::{error_norms, fit_order};
//!
//! let dx = [0.04, 0.02, 0.01];
//! let err: Vec<f64> = dx.iter().map(|h| 0.3 * h * h).collect();
//! let fit = fit_order(&dx, &err)?;
//! assert!((fit.order - 2.0).abs() < 1e-12);
//!
//! let n = error_norms(&[1.0, 2.1], &[1.0, 2.0], None)?;
//! assert!((n.linf - 0.1).abs() < 1e-12);
//! # Ok::<(), exisph_analysis::AnalysisError>(())
//! ```

pub mod convergence;
pub mod error;
pub mod norms;
pub mod plot;
pub mod signal;
pub mod table;

pub use convergence::{
    fit_order, pairwise_orders, richardson_extrapolate, richardson_three_grids, GridConvergence, OrderFit,
    GCI_SAFETY_FACTOR_THREE_GRIDS,
};
pub use error::{AnalysisError, Result};
pub use norms::{
    error_norms, field_norms, l1_error, l2_error, linf_error, relative_error_norms, relative_vector_error_norms,
    relative_vector_error_norms_flat, vector_error_norms, vector_error_norms_flat, ErrorNorms, Norm,
};
pub use plot::{
    line_plot, loglog_convergence, scatter_plot, ConvergencePlotOptions, ConvergenceSeries, FitLine, LegendPosition,
    LinePlotOptions, PlotFiles, ScatterPlotOptions, XySeries,
};
pub use table::{Cell, CsvFloats, FloatFormat, Table};
