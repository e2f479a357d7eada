//! A scene's settings, and the one table that describes them.
//!
//! - [`SolverSettings`]: the numerical settings as the engine uses them (SI units), with
//!   their defaults ([`SolverSettings::default`], the only place defaults are written).
//! - [`SceneSpec`]: the same as the flat map a script passes to `scene(#{ … })`, plus
//!   the grid cell, gravity and friction; it deserialises with serde (unknown keys are an
//!   error) from a script map, JSON or any other serde format.
//! - [`KEYS`]: the table of those keys, with unit, kind, allowed range and meaning. It
//!   drives the range checks ([`SceneSpec::check`], [`SolverSettings::validate`]), the
//!   parsing of a script's map (which keys exist, and of which kind) and the reference
//!   table of docs/scripting.md ([`markdown_table`], kept equal by a test).

use serde::{Deserialize, Serialize};

use crate::contact::{BodyPairing, ContactSettings, ContactSolver};
use crate::error::{check_range, Error, Result};
use crate::io::fmt_f64;
use crate::math::Vec2;
use crate::mpm::Kinematics;
use crate::names::{self, Named};

/// Numerical settings, all script-visible, SI units.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct SolverSettings {
    /// Time step h (s).
    pub dt: f64,
    /// θ of the Moreau–Jean scheme, in [0.5, 1] (0.5: no numerical dissipation), or
    /// `None` (the default) for [`crate::scene::auto_theta`]: θ(h) = ½ + ½ h/(h + t_e)
    /// with t_e the explicit step, which damps what the step cannot resolve and tends to
    /// ½ as h → 0.
    #[serde(default)]
    pub theta: Option<f64>,
    /// FLIP fraction of the particle velocity update, in [0, 1] (1: FLIP, 0: PIC).
    pub flip: f64,
    pub kinematics: Kinematics,
    /// Newton tolerance on ‖R‖ relative to the momentum and impulses in play (-).
    pub newton_tolerance: f64,
    /// Newton iteration cap.
    pub newton_max_iterations: usize,
    pub contact: ContactSettings,
    /// Material points per cell and direction at generation (2 → 2×2, the paper's).
    pub points_per_cell: usize,
    /// Floor of the adaptive time step (s): a step that fails (Newton or NLGS not
    /// converged, a non-finite value, a point volume ≤ 0) is retried from the state before
    /// it with h/2, down to this. `None`: dt/1024 (ten halvings).
    #[serde(default)]
    pub dt_min: Option<f64>,
    /// After this many consecutive steps accepted without a retry, a reduced step grows
    /// by ×1.5, up to `dt` again.
    #[serde(default = "default_dt_grow_after")]
    pub dt_grow_after: usize,
    /// Ghost penalty β (-): the viscosity η = β E' t_c (E' = E/(1 − ν²), t_c = cell ·
    /// √(ρ/E'), see `mpm::ghost_time`) that ties a body's boundary nodes to the smooth
    /// extension of its interior (see `mpm::GHOST_BOUNDARY_MASS_FRACTION`); 0 switches
    /// it off. A viscosity, so what it does does not depend on the time step.
    #[serde(default = "default_ghost_penalty")]
    pub ghost_penalty: f64,
    /// Ghost hold β_h (-): the stiffness β_h E' of an elastic spring on the third
    /// differences of each body's *total* displacement along the ghost-penalty lines
    /// (see `mpm::ghost`). Unlike the penalty's viscosity, what it holds does not relax
    /// with the duration of the loading; 0 switches it off.
    #[serde(default)]
    pub ghost_hold: f64,
}

fn default_dt_grow_after() -> usize {
    10
}

/// β = 0.3: a small β, whose cost (the stiffening of coarse particles, whose boundary it
/// keeps from bending) falls with the cell (η ∝ t_c ∝ cell); the measurements behind
/// the choice are in docs/decisions.md, "Ghost penalty".
fn default_ghost_penalty() -> f64 {
    0.3
}

/// Number of halvings that the default `dt_min` = dt/1024 allows.
pub const DEFAULT_HALVINGS: i32 = 10;

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            dt: 1e-5,
            theta: None,
            flip: 1.0,
            kinematics: Kinematics::Small,
            newton_tolerance: 1e-8,
            newton_max_iterations: 25,
            contact: ContactSettings::default(),
            points_per_cell: 2,
            dt_min: None,
            dt_grow_after: default_dt_grow_after(),
            ghost_penalty: default_ghost_penalty(),
            ghost_hold: 0.0,
        }
    }
}

impl SolverSettings {
    /// The floor of the adaptive time step (s): `dt_min`, or dt/1024 when unset.
    pub fn dt_floor(&self) -> f64 {
        self.dt_min
            .unwrap_or(self.dt * 0.5f64.powi(DEFAULT_HALVINGS))
            .min(self.dt)
    }

    /// Checks every setting against the ranges of [`KEYS`].
    pub fn validate(&self) -> Result<()> {
        let spec = SceneSpec::from_settings(None, 1.0, self, Vec2::zeros(), 0.0);
        spec.check_keys(|k| !matches!(k.name, "cell" | "gravity" | "friction" | "name"))
    }
}

/// A scene's settings as a script writes them: one field per key of `scene(#{ … })`,
/// flat, in SI units (see [`KEYS`] for each key's unit, range and meaning). Keys left
/// out take the defaults of [`SolverSettings::default`]; `cell` has none (NaN, which
/// [`SceneSpec::check`] refuses).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneSpec {
    /// The scene's name (its output directory; checked by the front end).
    pub name: Option<String>,
    /// Grid cell size (m).
    pub cell: f64,
    /// Time step (s).
    pub dt: f64,
    /// θ of the Moreau–Jean scheme, `None`: `"auto"`.
    #[serde(deserialize_with = "theta_or_auto", serialize_with = "theta_word")]
    pub theta: Option<f64>,
    /// FLIP fraction (-).
    pub flip: f64,
    #[serde(deserialize_with = "names::deserialize", serialize_with = "name_of")]
    pub kinematics: Kinematics,
    /// Relative Newton tolerance (-).
    pub newton_tolerance: f64,
    pub newton_max_iterations: usize,
    /// Relative contact-law violation (-).
    pub contact_tolerance: f64,
    pub contact_max_iterations: usize,
    /// Relaxation of the Gauss–Seidel updates (-).
    pub contact_relaxation: f64,
    /// Overlap left alone (cells).
    pub contact_slop: f64,
    #[serde(deserialize_with = "names::deserialize", serialize_with = "name_of")]
    pub contact_solver: ContactSolver,
    #[serde(deserialize_with = "names::deserialize", serialize_with = "name_of")]
    pub body_contact: BodyPairing,
    /// Spacing of the body-contact markers (cells, a whole number of quarter cells).
    pub body_contact_spacing: f64,
    pub points_per_cell: usize,
    /// Floor of the adaptive step (s); `None`: dt/1024.
    pub dt_min: Option<f64>,
    pub dt_grow_after: usize,
    /// Ghost penalty β (-).
    pub ghost_penalty: f64,
    /// Ghost hold β_h (-).
    pub ghost_hold: f64,
    /// Body force per unit mass (m/s²).
    pub gravity: [f64; 2],
    /// Coulomb coefficient between bodies (-).
    pub friction: f64,
}

impl Default for SceneSpec {
    fn default() -> Self {
        SceneSpec::from_settings(
            None,
            f64::NAN,
            &SolverSettings::default(),
            Vec2::zeros(),
            0.0,
        )
    }
}

fn theta_or_auto<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Option<f64>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum NumberOrWord {
        Number(f64),
        Word(String),
    }
    match NumberOrWord::deserialize(d)? {
        NumberOrWord::Number(t) => Ok(Some(t)),
        NumberOrWord::Word(w) if w == "auto" => Ok(None),
        NumberOrWord::Word(w) => Err(serde::de::Error::custom(format!(
            "theta: \"{w}\": allowed a number in [0.5, 1] or \"auto\""
        ))),
    }
}

fn theta_word<S: serde::Serializer>(t: &Option<f64>, s: S) -> std::result::Result<S::Ok, S::Error> {
    match t {
        Some(t) => s.serialize_f64(*t),
        None => s.serialize_str("auto"),
    }
}

fn name_of<S: serde::Serializer, T: Named>(v: &T, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(v.name())
}

impl SceneSpec {
    /// The spec that describes `settings` on a grid of `cell` (m), with `gravity` (m/s²)
    /// and the Coulomb coefficient `friction` between bodies.
    pub fn from_settings(
        name: Option<String>,
        cell: f64,
        settings: &SolverSettings,
        gravity: Vec2,
        friction: f64,
    ) -> SceneSpec {
        let c = &settings.contact;
        SceneSpec {
            name,
            cell,
            dt: settings.dt,
            theta: settings.theta,
            flip: settings.flip,
            kinematics: settings.kinematics,
            newton_tolerance: settings.newton_tolerance,
            newton_max_iterations: settings.newton_max_iterations,
            contact_tolerance: c.tolerance,
            contact_max_iterations: c.max_iterations,
            contact_relaxation: c.relaxation,
            contact_slop: c.slop_cells,
            contact_solver: c.solver,
            body_contact: c.pairing,
            body_contact_spacing: c.body_marker_spacing as f64 / MARKERS_PER_CELL,
            points_per_cell: settings.points_per_cell,
            dt_min: settings.dt_min,
            dt_grow_after: settings.dt_grow_after,
            ghost_penalty: settings.ghost_penalty,
            ghost_hold: settings.ghost_hold,
            gravity: [gravity.x, gravity.y],
            friction,
        }
    }

    /// Checks every key against its range in [`KEYS`].
    pub fn check(&self) -> Result<()> {
        self.check_keys(|_| true)
    }

    fn check_keys(&self, which: impl Fn(&Key) -> bool) -> Result<()> {
        // Markers lie a quarter cell apart: the spacing is a whole number of them.
        let markers = MARKERS_PER_CELL * self.body_contact_spacing;
        if !(1.0..=8.0).contains(&markers) || (markers - markers.round()).abs() > 1e-9 {
            return Err(Error::range(
                "body_contact_spacing",
                fmt_f64(self.body_contact_spacing),
                "allowed 0.25, 0.5, … or 2 cells (a whole number of quarter cells)",
            ));
        }
        for key in KEYS.iter().filter(|k| which(k)) {
            if let Value::Number(x) = (key.get)(self) {
                key.check(x)?;
            }
        }
        if let Some(m) = self.dt_min {
            check_range(
                "dt_min",
                m,
                Some((0.0, false)),
                Some((self.dt, true)),
                "s (up to dt)",
            )?;
        }
        Ok(())
    }

    /// The engine's settings, after [`SceneSpec::check`].
    pub fn solver_settings(&self) -> Result<SolverSettings> {
        self.check()?;
        let mut contact = ContactSettings {
            tolerance: self.contact_tolerance,
            max_iterations: self.contact_max_iterations,
            relaxation: self.contact_relaxation,
            slop_cells: self.contact_slop,
            pairing: self.body_contact,
            solver: self.contact_solver,
            ..ContactSettings::default()
        };
        contact.body_marker_spacing =
            (MARKERS_PER_CELL * self.body_contact_spacing).round() as usize;
        Ok(SolverSettings {
            dt: self.dt,
            theta: self.theta,
            flip: self.flip,
            kinematics: self.kinematics,
            newton_tolerance: self.newton_tolerance,
            newton_max_iterations: self.newton_max_iterations,
            contact,
            points_per_cell: self.points_per_cell,
            dt_min: self.dt_min,
            dt_grow_after: self.dt_grow_after,
            ghost_penalty: self.ghost_penalty,
            ghost_hold: self.ghost_hold,
        })
    }

    /// Gravity as a vector (m/s²).
    pub fn gravity(&self) -> Vec2 {
        Vec2::new(self.gravity[0], self.gravity[1])
    }
}

/// Contact markers per cell (they lie a quarter cell apart, see `contact::detect`).
const MARKERS_PER_CELL: f64 = 4.0;

mod keys;
#[cfg(test)]
mod tests;

pub use keys::{key, markdown_table, Key, Kind, Value, KEYS};
