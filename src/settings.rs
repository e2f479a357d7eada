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

/// What a key's value is.
#[derive(Clone, Copy)]
pub enum Kind {
    /// A number (a script's integers are accepted).
    Number,
    /// A whole number.
    Count,
    /// One of the names that `names()` lists ([`Named`]).
    Word { names: fn() -> Vec<&'static str> },
    /// A number, or the word given.
    NumberOr(&'static str),
    /// An array `[x, y]` of two finite numbers.
    Vector,
    /// A string.
    Text,
}

/// A key's value in a [`SceneSpec`].
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Number(f64),
    Word(&'static str),
    Vector([f64; 2]),
    Text(String),
    /// Not set: the key's [`Key::unset`] applies.
    Unset,
}

/// One key of `scene(#{ … })`.
pub struct Key {
    pub name: &'static str,
    /// Unit ("-": dimensionless).
    pub unit: &'static str,
    pub kind: Kind,
    /// Whether a script must give it.
    pub required: bool,
    /// Allowed range: lower and upper bound, `true` where the bound is allowed.
    pub lo: Option<(f64, bool)>,
    pub hi: Option<(f64, bool)>,
    /// The key's value in a spec.
    pub get: fn(&SceneSpec) -> Value,
    /// What an unset value means (for the default column), where it can be unset.
    pub unset: &'static str,
    /// What the key sets.
    pub meaning: &'static str,
}

fn word_names<T: Named>() -> Vec<&'static str> {
    T::NAMES.iter().map(|(n, _)| *n).collect()
}

fn number(x: f64) -> Value {
    Value::Number(x)
}

fn count(x: usize) -> Value {
    Value::Number(x as f64)
}

/// The keys of `scene(#{ … })`, in the order of docs/scripting.md's table.
pub const KEYS: &[Key] = &[
    Key {
        name: "name",
        unit: "-",
        kind: Kind::Text,
        required: false,
        lo: None,
        hi: None,
        get: |s| s.name.clone().map_or(Value::Unset, Value::Text),
        unset: "none",
        meaning: "1 to 64 letters, digits, `_`, `-`: the scene writes into `<out>/<name>/`; \
                  not `particles`, `outlines`, `walls`, `contacts`, `force_chains`",
    },
    Key {
        name: "cell",
        unit: "m",
        kind: Kind::Number,
        required: true,
        lo: Some((0.0, false)),
        hi: None,
        get: |s| number(s.cell),
        unset: "",
        meaning: "grid cell size",
    },
    Key {
        name: "dt",
        unit: "s",
        kind: Kind::Number,
        required: true,
        lo: Some((0.0, false)),
        hi: None,
        get: |s| number(s.dt),
        unset: "",
        meaning: "time step (the largest the adaptive stepping uses)",
    },
    Key {
        name: "dt_min",
        unit: "s",
        kind: Kind::Number,
        required: false,
        lo: Some((0.0, false)),
        hi: None,
        get: |s| s.dt_min.map_or(Value::Unset, Value::Number),
        unset: "dt/1024",
        meaning: "floor of the adaptive time step, at most `dt`; `dt_min: dt` turns retries \
                  off",
    },
    Key {
        name: "dt_grow_after",
        unit: "-",
        kind: Kind::Count,
        required: false,
        lo: Some((1.0, true)),
        hi: None,
        get: |s| count(s.dt_grow_after),
        unset: "",
        meaning: "easy steps (no retry) before a reduced step grows ×1.5, up to `dt`",
    },
    Key {
        name: "theta",
        unit: "-",
        kind: Kind::NumberOr("auto"),
        required: false,
        lo: Some((0.5, true)),
        hi: Some((1.0, true)),
        get: |s| s.theta.map_or(Value::Word("auto"), Value::Number),
        unset: "",
        meaning: "θ of the Moreau–Jean scheme; `\"auto\"`: θ(h) = ½ + ½ h/(h + t_e), t_e = \
                  cell/c_p the explicit step (damps what the step cannot resolve, → ½ as \
                  h → 0); 0.5: no numerical damping",
    },
    Key {
        name: "flip",
        unit: "-",
        kind: Kind::Number,
        required: false,
        lo: Some((0.0, true)),
        hi: Some((1.0, true)),
        get: |s| number(s.flip),
        unset: "",
        meaning: "FLIP fraction of the velocity update (0: PIC). Below 1 the PIC part \
                  smooths the velocity at every step, a viscosity ≈ (1 − flip)·cell²/(3h) \
                  that grows as h → 0: results then depend on dt",
    },
    Key {
        name: "kinematics",
        unit: "-",
        kind: Kind::Word {
            names: word_names::<Kinematics>,
        },
        required: false,
        lo: None,
        hi: None,
        get: |s| Value::Word(s.kinematics.name()),
        unset: "",
        meaning: "`\"small\"`: infinitesimal strain (the paper's); `\"finite\"`: rotation-safe, \
                  Hencky",
    },
    Key {
        name: "newton_tolerance",
        unit: "-",
        kind: Kind::Number,
        required: false,
        lo: Some((0.0, false)),
        hi: Some((1.0, false)),
        get: |s| number(s.newton_tolerance),
        unset: "",
        meaning: "relative Newton residual",
    },
    Key {
        name: "newton_max_iterations",
        unit: "-",
        kind: Kind::Count,
        required: false,
        lo: Some((1.0, true)),
        hi: None,
        get: |s| count(s.newton_max_iterations),
        unset: "",
        meaning: "Newton iteration cap",
    },
    Key {
        name: "contact_solver",
        unit: "-",
        kind: Kind::Word {
            names: word_names::<ContactSolver>,
        },
        required: false,
        lo: None,
        hi: None,
        get: |s| Value::Word(s.contact_solver.name()),
        unset: "",
        meaning: "the method of the contact solve: Gauss–Seidel alone, semismooth Newton, \
                  Gauss–Seidel then Newton and MPRGP, or MPRGP (see below)",
    },
    Key {
        name: "contact_tolerance",
        unit: "-",
        kind: Kind::Number,
        required: false,
        lo: Some((0.0, false)),
        hi: Some((1.0, false)),
        get: |s| number(s.contact_tolerance),
        unset: "",
        meaning: "contact-law violation in velocity, relative (every method)",
    },
    Key {
        name: "contact_max_iterations",
        unit: "-",
        kind: Kind::Count,
        required: false,
        lo: Some((1.0, true)),
        hi: None,
        get: |s| count(s.contact_max_iterations),
        unset: "",
        meaning: "NLGS sweeps, Newton iterations and MPRGP products with W, together",
    },
    Key {
        name: "contact_relaxation",
        unit: "-",
        kind: Kind::Number,
        required: false,
        lo: Some((0.0, false)),
        hi: Some((2.0, false)),
        get: |s| number(s.contact_relaxation),
        unset: "",
        meaning: "relaxation of the Gauss–Seidel updates",
    },
    Key {
        name: "points_per_cell",
        unit: "-",
        kind: Kind::Count,
        required: false,
        lo: Some((1.0, true)),
        hi: Some((8.0, true)),
        get: |s| count(s.points_per_cell),
        unset: "",
        meaning: "material points per cell and direction",
    },
    Key {
        name: "gravity",
        unit: "m/s²",
        kind: Kind::Vector,
        required: false,
        lo: None,
        hi: None,
        get: |s| Value::Vector(s.gravity),
        unset: "",
        meaning: "body force per unit mass",
    },
    Key {
        name: "friction",
        unit: "-",
        kind: Kind::Number,
        required: false,
        lo: Some((0.0, true)),
        hi: None,
        get: |s| number(s.friction),
        unset: "",
        meaning: "Coulomb coefficient between bodies",
    },
    Key {
        name: "contact_slop",
        unit: "cell",
        kind: Kind::Number,
        required: false,
        lo: Some((0.0, true)),
        hi: None,
        get: |s| number(s.contact_slop),
        unset: "",
        meaning: "overlap between boundaries left alone; a deeper overlap is pushed back at \
                  up to 0.02 cell per explicit limit t_e = cell/c_p (0.02 c_p), whatever the \
                  step",
    },
    Key {
        name: "body_contact",
        unit: "-",
        kind: Kind::Word {
            names: word_names::<BodyPairing>,
        },
        required: false,
        lo: None,
        hi: None,
        get: |s| Value::Word(s.body_contact.name()),
        unset: "",
        meaning: "which boundary markers carry the contacts between two bodies (see below)",
    },
    Key {
        name: "body_contact_spacing",
        unit: "cell",
        kind: Kind::Number,
        required: false,
        lo: Some((0.25, true)),
        hi: Some((2.0, true)),
        get: |s| number(s.body_contact_spacing),
        unset: "",
        meaning: "in steps of 0.25: spacing of the contact markers between bodies \
                  (0.5: less interpenetration, see below)",
    },
    Key {
        name: "ghost_penalty",
        unit: "-",
        kind: Kind::Number,
        required: false,
        lo: Some((0.0, true)),
        hi: Some((1e6, true)),
        get: |s| number(s.ghost_penalty),
        unset: "",
        meaning: "β of the ghost penalty, a viscosity β E' t_c that ties each body's \
                  boundary nodes to its interior (0: off; see below)",
    },
    Key {
        name: "ghost_hold",
        unit: "-",
        kind: Kind::Number,
        required: false,
        lo: Some((0.0, true)),
        hi: Some((1e6, true)),
        get: |s| number(s.ghost_hold),
        unset: "",
        meaning: "β_h of the ghost hold, a spring β_h E' on the same lines that acts on the \
                  total displacement, so that slow loading does not relax it (0: off; see \
                  below)",
    },
];

/// The key called `name`.
pub fn key(name: &str) -> Option<&'static Key> {
    KEYS.iter().find(|k| k.name == name)
}

impl Key {
    /// Checks a numeric value against the key's range; the message names the key, the
    /// value and the allowed range.
    pub fn check(&self, x: f64) -> Result<()> {
        if let Kind::Count = self.kind {
            let lo = self.lo.map_or(0.0, |(l, _)| l);
            let ok = x.fract() == 0.0 && x >= lo && self.hi.is_none_or(|(h, _)| x <= h);
            if !ok {
                return Err(Error::range(
                    self.name,
                    fmt_f64(x),
                    &format!("allowed {}", self.allowed_counts()),
                ));
            }
            return Ok(());
        }
        let unit = if self.unit == "-" { "" } else { self.unit };
        check_range(self.name, x, self.lo, self.hi, unit).map(|_| ())
    }

    fn allowed_counts(&self) -> String {
        let lo = self.lo.map_or(0.0, |(l, _)| l);
        match self.hi {
            Some((h, _)) => format!("{lo} to {h}"),
            None => format!("{lo} or more"),
        }
    }

    /// The allowed values, as the reference table writes them.
    pub fn allowed(&self) -> String {
        let range = || {
            let lo = match self.lo {
                None => "(-inf".to_string(),
                Some((l, true)) => format!("[{}", fmt_f64(l)),
                Some((l, false)) => format!("({}", fmt_f64(l)),
            };
            let hi = match self.hi {
                None => "inf)".to_string(),
                Some((h, true)) => format!("{}]", fmt_f64(h)),
                Some((h, false)) => format!("{})", fmt_f64(h)),
            };
            format!("{lo}, {hi}")
        };
        match self.kind {
            Kind::Number => range(),
            Kind::Count => match (self.lo, self.hi) {
                (Some((l, _)), None) => format!("integer ≥ {l}"),
                _ => format!("integer {}", self.allowed_counts()),
            },
            Kind::Word { names } => {
                let q: Vec<String> = names().iter().map(|n| format!("`\"{n}\"`")).collect();
                q.join(", ")
            }
            Kind::NumberOr(w) => format!("`\"{w}\"` or a number in {}", range()),
            Kind::Vector => "[x, y]".to_string(),
            Kind::Text => "string".to_string(),
        }
    }

    /// The default, as the reference table writes it.
    pub fn default_text(&self) -> String {
        if self.required {
            return "required".into();
        }
        match (self.get)(&SceneSpec::default()) {
            Value::Number(x) => fmt_f64(x),
            Value::Word(w) => format!("`\"{w}\"`"),
            Value::Vector([x, y]) => format!("`[{}, {}]`", fmt_f64(x), fmt_f64(y)),
            Value::Text(t) => format!("`\"{t}\"`"),
            Value::Unset => self.unset.to_string(),
        }
    }
}

/// The reference table of `scene(#{ … })`'s keys, in Markdown (docs/scripting.md holds
/// it verbatim).
pub fn markdown_table() -> String {
    let mut out = String::from("| key | unit | default | allowed: meaning |\n|---|---|---|---|\n");
    for k in KEYS {
        out.push_str(&format!(
            "| `{}` | {} | {} | {}: {} |\n",
            k.name,
            k.unit,
            k.default_text(),
            k.allowed(),
            k.meaning
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spec_of_the_default_settings_gives_them_back() {
        let d = SolverSettings::default();
        let spec = SceneSpec::from_settings(None, 0.01, &d, Vec2::new(0.0, -9.81), 0.3);
        let back = spec.solver_settings().unwrap();
        // The two structs hold the same values: their serialisations agree.
        assert_eq!(
            serde_json::to_string(&back).unwrap(),
            serde_json::to_string(&d).unwrap()
        );
        assert_eq!(spec.gravity(), Vec2::new(0.0, -9.81));
    }

    #[test]
    fn every_key_is_a_field_of_the_spec_and_every_field_a_key() {
        let json = serde_json::to_value(SceneSpec::default()).unwrap();
        let fields: Vec<&String> = json.as_object().unwrap().keys().collect();
        for k in KEYS {
            assert!(
                fields.iter().any(|f| *f == k.name),
                "{} is no field",
                k.name
            );
        }
        for f in fields {
            assert!(key(f).is_some(), "field {f} is not in KEYS");
        }
    }

    #[test]
    fn the_default_spec_passes_its_checks_and_each_bound_is_enforced() {
        let mut s = SceneSpec::default();
        s.cell = 0.01;
        s.check().unwrap();
        // Each numeric key just outside its bounds is refused, with its name.
        for k in KEYS {
            for (bound, below) in [(k.lo, true), (k.hi, false)] {
                let Some((b, closed)) = bound else { continue };
                let step = if b == 0.0 { 1e-9 } else { b.abs() * 1e-9 };
                let bad = match (closed, below) {
                    (true, true) => b - step,
                    (true, false) => b + step,
                    (false, _) => b,
                };
                let mut json = serde_json::to_value(&s).unwrap();
                json[k.name] = if matches!(k.kind, Kind::Count) {
                    serde_json::json!((b + if below { -1.0 } else { 1.0 }).max(0.0) as u64)
                } else {
                    serde_json::json!(bad)
                };
                let Ok(t) = serde_json::from_value::<SceneSpec>(json) else {
                    continue;
                };
                let e = t.check().expect_err(k.name).to_string();
                assert!(e.contains(k.name), "{e}");
            }
        }
    }

    #[test]
    fn unknown_keys_are_refused() {
        let r = serde_json::from_str::<SceneSpec>(r#"{"cell": 0.01, "dtt": 1e-5}"#);
        assert!(r.unwrap_err().to_string().contains("dtt"));
        let s: SceneSpec =
            serde_json::from_str(r#"{"cell": 0.01, "theta": "auto", "kinematics": "finite"}"#)
                .unwrap();
        assert_eq!(s.theta, None);
        assert_eq!(s.kinematics, Kinematics::Finite);
        assert!(serde_json::from_str::<SceneSpec>(r#"{"kinematics": "big"}"#).is_err());
    }

    #[test]
    fn a_spacing_between_quarter_cells_is_refused() {
        let mut s = SceneSpec {
            cell: 0.01,
            ..SceneSpec::default()
        };
        s.body_contact_spacing = 0.3;
        assert!(s.check().unwrap_err().to_string().contains("quarter"));
        s.body_contact_spacing = 0.5;
        assert_eq!(s.solver_settings().unwrap().contact.body_marker_spacing, 2);
    }
}

#[cfg(test)]
mod docs_table {
    /// docs/scripting.md holds [`super::markdown_table`] verbatim between two markers, so
    /// the reference a user reads is the table the engine checks against.
    /// `MPMCD_BLESS=1` writes the table into the file.
    #[test]
    fn the_scripting_reference_holds_the_settings_table() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/scripting.md");
        let text = std::fs::read_to_string(path).unwrap();
        let (begin, end) = ("<!-- scene keys: begin -->\n", "<!-- scene keys: end -->");
        let a = text.find(begin).expect("begin marker") + begin.len();
        let b = text.find(end).expect("end marker");
        let table = super::markdown_table();
        if std::env::var_os("MPMCD_BLESS").is_some() {
            std::fs::write(path, format!("{}{table}{}", &text[..a], &text[b..])).unwrap();
            return;
        }
        assert_eq!(
            &text[a..b],
            table,
            "docs/scripting.md's scene-key table differs from settings::KEYS \
             (MPMCD_BLESS=1 cargo test --lib docs_table rewrites it)"
        );
    }
}
