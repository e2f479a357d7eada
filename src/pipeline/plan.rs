//! The effects plan: which stages a step runs, decided from the scene alone
//! (docs/design.md, "Effects plan").

use crate::material::Volumetric;
use crate::mpm::Kinematics;
use crate::scene::counters::Stage;
use crate::scene::Scene;

/// Which effects a scene calls for; decided from the scene alone (docs/design.md, "Effects plan").
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Plan {
    /// Some material can yield: the Newton loop with radial return runs.
    pub plasticity: bool,
    /// Some friction coefficient is positive: contacts are 2D (stick/slip).
    pub friction: bool,
    /// Gravity is non-zero: nodal body forces.
    pub gravity: bool,
    /// Two or more bodies: body–body detection and contacts.
    pub body_contact: bool,
    /// Walls exist: wall contacts.
    pub walls: bool,
    /// Nonlinear step (plasticity or finite kinematics): Newton iterations. The
    /// anti-locking option alone does not make a step nonlinear: with small kinematics
    /// its B-bar strain is linear in the displacement, so one solve stays exact.
    pub newton: bool,
    /// Some body's material averages its volume change per cell (F-bar / B-bar).
    #[serde(default)]
    pub anti_locking: bool,
    /// The ghost penalty ties the boundary nodes of each body to its interior
    /// (`ghost_penalty` > 0; see `mpm::GHOST_BOUNDARY_MASS_FRACTION`).
    #[serde(default)]
    pub ghost_penalty: bool,
}

impl Plan {
    /// Stages a step of this plan executes.
    pub fn stages(&self) -> Vec<Stage> {
        let contact = self.walls || self.body_contact;
        Stage::ALL
            .into_iter()
            .filter(|s| match s {
                Stage::WallMotion => self.walls,
                Stage::ContactDetection | Stage::Delassus | Stage::ContactSolve => contact,
                _ => true,
            })
            .collect()
    }

    /// One line per effect, for `--plan` and the run summary.
    pub fn describe(&self) -> Vec<(String, String)> {
        let yn = |b: bool| if b { "yes" } else { "no" }.to_string();
        vec![
            (
                "plasticity (Newton + radial return)".into(),
                yn(self.plasticity),
            ),
            (
                "Newton iterations".into(),
                if self.newton {
                    "yes".into()
                } else {
                    "no: one linear solve per step".into()
                },
            ),
            (
                "friction (Coulomb stick/slip)".into(),
                if self.friction {
                    "yes".into()
                } else {
                    "no: scalar frictionless contact".into()
                },
            ),
            (
                "anti-locking (F-bar/B-bar)".into(),
                match (self.anti_locking, self.newton) {
                    (false, _) => "no".into(),
                    (true, false) => "yes: cell-averaged B-bar, still linear".into(),
                    (true, true) => "yes: cell-averaged volume change".into(),
                },
            ),
            (
                "ghost penalty at the boundary nodes".into(),
                yn(self.ghost_penalty),
            ),
            ("gravity".into(), yn(self.gravity)),
            ("body-body contact".into(), yn(self.body_contact)),
            ("walls".into(), yn(self.walls)),
        ]
    }
}

impl Scene {
    /// The effects this scene calls for.
    pub fn plan(&self) -> Plan {
        let plasticity = self
            .bodies
            .iter()
            .any(|b| self.materials[b.material].is_plastic());
        let body_contact = self.bodies.len() >= 2;
        let walls = !self.walls.is_empty() && !self.bodies.is_empty();
        let friction = (body_contact && self.friction > 0.0)
            || (walls && self.walls.iter().any(|w| w.friction > 0.0));
        Plan {
            plasticity,
            friction,
            gravity: self.gravity.norm() > 0.0,
            body_contact,
            walls,
            newton: plasticity || self.settings.kinematics == Kinematics::Finite,
            anti_locking: self
                .bodies
                .iter()
                .any(|b| self.materials[b.material].volumetric() == Volumetric::FBar),
            ghost_penalty: self.settings.ghost_penalty > 0.0 || self.settings.ghost_hold > 0.0,
        }
    }
}
