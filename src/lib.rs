//! # exisph
//!
//! The fully-explicit incompressible SPH of D. A. Barcarolo, D. Le Touzé, F. de Vuyst,
//! "Validation of a new fully-explicit incompressible smoothed particle hydrodynamics method",
//! 10th World Congress on Computational Mechanics (WCCM 2012), São Paulo, 2012 (Blucher
//! Mechanical Engineering Proceedings 1(1), 2014), with the reference schemes it is compared
//! against. Equation numbers in the documentation refer to that paper.
//!
//! One code path serves 2D and 3D: every type is generic over the dimension `D`
//! (a const generic, with positions as [`nalgebra::SVector<f64, D>`]).

pub mod boundary;
pub mod checkpoint;
pub mod config;
pub mod domain;
pub mod error;
pub mod expression;
pub mod free_surface;
pub mod geometry;
pub mod incompressibility;
pub mod kernel;
pub mod lattice;
pub mod neighbours;
pub mod operators;
pub mod output;
pub mod parallel;
pub mod particles;
pub mod ppe;
pub mod runner;
pub mod schemes;
pub mod setup;
pub mod simulation;
pub mod stabilisation;
pub mod stability;
pub mod stages;
pub mod verification;
pub mod world;

pub use domain::{Domain, Vector};
pub use kernel::{Kernel, KernelKind};
pub use neighbours::{NeighbourError, NeighbourList, NeighbourSearch};
pub use particles::{Kind, Particles};
