//! # mpmcd
//!
//! Implicit Material Point Method coupled with Contact Dynamics (MPM-CD) for soft,
//! deformable particles in 2D plane strain. All quantities are SI: m, s, Pa, kg/m³;
//! forces of plane strain are per metre of thickness (N/m).

pub mod error;
pub mod fit;
pub mod generate;
pub mod material;
pub mod math;

pub use error::{Error, Result};
