//! What a step did and where the time went: the stages of a step, their call counts and
//! wall time, and the per-step report.

use std::collections::HashMap;
use std::time::Duration;

use crate::contact::ContactReport;

/// The stages of one step, in pipeline order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Stage {
    WallMotion,
    ParticleToGrid,
    ContactDetection,
    Material,
    Factorize,
    FreeVelocity,
    Delassus,
    ContactSolve,
    GridToParticle,
}

impl Stage {
    pub const ALL: [Stage; 9] = [
        Stage::WallMotion,
        Stage::ParticleToGrid,
        Stage::ContactDetection,
        Stage::Material,
        Stage::Factorize,
        Stage::FreeVelocity,
        Stage::Delassus,
        Stage::ContactSolve,
        Stage::GridToParticle,
    ];

    pub fn name(&self) -> &'static str {
        match self {
            Stage::WallMotion => "wall_motion",
            Stage::ParticleToGrid => "particle_to_grid",
            Stage::ContactDetection => "contact_detection",
            Stage::Material => "material",
            Stage::Factorize => "factorize",
            Stage::FreeVelocity => "free_velocity",
            Stage::Delassus => "delassus",
            Stage::ContactSolve => "contact_solve",
            Stage::GridToParticle => "grid_to_particle",
        }
    }
}

/// Calls and time per stage.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Counters {
    pub calls: HashMap<Stage, u64>,
    pub time: HashMap<Stage, Duration>,
}

impl Counters {
    pub fn add(&mut self, s: Stage, d: Duration) {
        *self.calls.entry(s).or_default() += 1;
        *self.time.entry(s).or_default() += d;
    }

    pub fn calls(&self, s: Stage) -> u64 {
        self.calls.get(&s).copied().unwrap_or(0)
    }

    pub fn seconds(&self, s: Stage) -> f64 {
        self.time.get(&s).map(|d| d.as_secs_f64()).unwrap_or(0.0)
    }
}

/// Mean times of a run of steps (see [`Scene::timed_steps`]).
#[derive(Clone, Debug)]
pub struct StepTimes {
    /// Wall seconds per step.
    pub step: f64,
    /// Each stage that ran: its wall seconds per step, from the stage timers.
    pub stages: Vec<(Stage, f64)>,
}

/// What one step did.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct StepReport {
    pub newton_iterations: usize,
    pub newton_residual: f64,
    pub contact: ContactReport,
    /// Sum of NLGS iterations over the Newton iterations.
    pub contact_iterations: usize,
    pub wall_seconds: f64,
    /// Step size of this step (s), after any retries.
    pub dt: f64,
    /// Attempts of this step that failed and were retried with a halved dt.
    pub retries: usize,
}
