//! Time-stepping schemes. Each advances a [`crate::simulation::World`] by one step through
//! the stages of [`crate::stages::Stage`] its scene calls for.

pub mod explicit_isph;
pub mod jacobi_lag;
pub mod semi_implicit_isph;
pub mod wcsph;
