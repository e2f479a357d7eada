//! The engine's physics and numerics, tested from Rust: analytic solutions, invariants,
//! finite-difference tangents, convergence in resolution and time step, and the FEM
//! reference. One test binary; each module is one subject.

#[path = "../common/mod.rs"]
mod common;

mod anti_locking;
mod boundary_accuracy;
mod contact;
mod contact_solver;
mod engine_core;
mod plasticity;
mod stability;
mod time_step;
