//! The scripting API: the keys its maps may carry and the functions a script calls,
//! registered by group ([`register`]). The handles a script holds and the access to the
//! shared run state through them are in `script::handles`.

mod analysis;
mod plot;
mod register;
mod settings;

use super::driver::run_until;
use super::handles::*;
use super::plan::print_plan;
use analysis::*;
use plot::*;
pub use register::register;
use settings::*;

use super::{Every, ScriptScene, SharedRef};

use crate::material::{LinearElastic, Material, Volumetric, VonMises};

use crate::math::Vec2;

use crate::scene::Scene;

const ELASTIC_KEYS: &[&str] = &["young", "poisson", "density", "volumetric"];

const VON_MISES_KEYS: &[&str] = &[
    "young",
    "poisson",
    "density",
    "volumetric",
    "yield_stress",
    "hardening",
];

const PACKING_KEYS: &[&str] = &[
    "count",
    "d_min",
    "d_max",
    "seed",
    "width",
    "target_fraction",
    "prep_friction",
];

const FIT_KEYS: &[&str] = &[
    "file",
    "young",
    "poisson",
    "yield_stress",
    "hardening",
    "f_e",
    "f_g",
    "p_c",
    "c1",
    "c2",
    "free",
    "tie_to_jamming",
];

const DISC_KEYS: &[&str] = &["center", "radius", "material", "velocity"];

const WALL_KEYS: &[&str] = &["point", "normal", "friction", "velocity"];

const PLOT_KEYS: &[&str] = &[
    "file", "title", "x_label", "y_label", "series", "log_x", "log_y",
];

const SERIES_KEYS: &[&str] = &["label", "x", "y", "style"];

const PACKING_PLOT_KEYS: &[&str] = &["file", "title"];
