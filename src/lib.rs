//! # mpmcd
//!
//! Implicit Material Point Method coupled with Contact Dynamics (MPM-CD) for soft,
//! deformable particles in 2D plane strain. All quantities are SI: m, s, Pa, kg/m³;
//! forces of plane strain are per metre of thickness (N/m).

pub mod analysis;
pub mod body;
pub mod checkpoint;
pub mod compaction_box;
pub mod contact;
pub mod error;
pub mod generate;
pub mod grid;
pub mod io;
pub mod material;
pub mod math;
pub mod memory;
pub mod mpm;
pub mod names;
pub mod outline;
pub mod output;
pub mod pipeline;
pub mod run;
pub mod scene;
pub mod script;
pub mod settings;
pub mod shape;
pub mod wall;

pub use error::{Error, Result};
pub use pipeline::Plan;
pub use scene::Scene;
pub use settings::{SceneSpec, SolverSettings};
