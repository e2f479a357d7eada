//! The table of `scene(#{ … })`'s keys: unit, kind, allowed range, meaning; and the
//! Markdown reference table made from it.

use super::SceneSpec;
use crate::contact::{BodyPairing, ContactSolver};
use crate::error::{check_range, Error, Result};
use crate::io::fmt_f64;
use crate::mpm::Kinematics;
use crate::names::Named;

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
