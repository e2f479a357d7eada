//! The adaptive step-size controller (docs/design.md, "Method"): the step the next step
//! tries is the scene's `dt`, halved after each failed attempt down to
//! `SolverSettings::dt_floor`, and grown back by ×[`DT_GROWTH`] after `dt_grow_after`
//! steps accepted without a retry.

use serde::{Deserialize, Serialize};

/// Factor by which a reduced time step grows back after `dt_grow_after` easy steps (-):
/// slow enough that a step that just failed at h is not tried again at h right away
/// (1.5² > 2 takes two growths to exceed the failed size).
pub const DT_GROWTH: f64 = 1.5;

/// The controller's state; a checkpoint holds it, except the retries by cause.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepSize {
    /// Step size the next step will try (s): the scene's `dt`, or less after failed
    /// steps.
    pub current_dt: f64,
    /// Failed attempts retried with a smaller step, over the whole run.
    pub retries_total: u64,
    /// Consecutive steps accepted without a retry (for growing `current_dt` back).
    pub(crate) easy_steps: usize,
    /// The scene's `dt` when `current_dt` was last set from it: a changed `dt` (a script
    /// or test changing the step) resets `current_dt`.
    pub(crate) user_dt: f64,
    /// Retries counted by cause ([`crate::Error::step_failure_cause`]), in the order first
    /// met; for the run's summary. Not in checkpoints: a resumed run counts from its
    /// resumption.
    #[serde(skip)]
    pub retry_causes: Vec<(String, u64)>,
}

impl StepSize {
    /// A controller that starts at the step `dt` (s).
    pub fn new(dt: f64) -> StepSize {
        StepSize {
            current_dt: dt,
            user_dt: dt,
            ..StepSize::default()
        }
    }

    /// The step (s) the next step tries when the scene's step is `dt`: `current_dt`, or
    /// `dt` itself after `dt` has changed.
    pub fn next(&mut self, dt: f64) -> f64 {
        if dt != self.user_dt || self.current_dt.is_nan() || self.current_dt <= 0.0 {
            self.current_dt = dt;
            self.user_dt = dt;
            self.easy_steps = 0;
        }
        self.current_dt.min(dt)
    }

    /// An attempt failed for `cause` and is retried with a smaller step.
    pub fn retried(&mut self, cause: &str) {
        self.retries_total += 1;
        super::tally(&mut self.retry_causes, cause, 1);
    }

    /// The step failed at the floor `dt` (s): the next step starts from it.
    pub fn failed_at(&mut self, dt: f64) {
        self.current_dt = dt;
        self.easy_steps = 0;
    }

    /// A step of `dt` (s) was accepted after `retries` retries: keep a reduced step until
    /// `grow_after` easy steps, then grow it by [`DT_GROWTH`] up to `dt_max` (s).
    pub fn accepted(&mut self, dt: f64, retries: usize, dt_max: f64, grow_after: usize) {
        if retries > 0 {
            self.current_dt = dt;
            self.easy_steps = 0;
        } else {
            self.easy_steps += 1;
            if self.easy_steps >= grow_after && dt < dt_max {
                self.current_dt = (DT_GROWTH * dt).min(dt_max);
                self.easy_steps = 0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reduced_step_grows_back_after_the_easy_steps_and_resets_when_dt_changes() {
        let mut c = StepSize::new(1.0);
        assert_eq!(c.next(1.0), 1.0);
        c.retried("newton");
        c.accepted(0.5, 1, 1.0, 2);
        assert_eq!((c.next(1.0), c.retries_total), (0.5, 1));
        c.accepted(0.5, 0, 1.0, 2);
        assert_eq!(c.next(1.0), 0.5);
        c.accepted(0.5, 0, 1.0, 2);
        assert_eq!(c.next(1.0), 0.75);
        // A new scene step resets the controller to it.
        assert_eq!(c.next(2.0), 2.0);
        assert_eq!(c.retry_causes, vec![("newton".to_string(), 1)]);
    }
}
