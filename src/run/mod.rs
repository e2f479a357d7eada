//! The run driver: steps a scene until a condition holds, with observers on a schedule
//! of simulated time, wall velocity laws, an interrupt flag and the output directory.
//! It needs no script: a Rust program builds a [`Scene`] and an [`Output`] and calls
//! [`Run::run_until`] (see `examples/single_disc_rust.rs`). The Rhai bindings drive their
//! scenes through the same loop ([`drive`]) and the same observer schedule
//! ([`Schedule`]).
//!
//! One pass of the loop, in this order (the order is [`drive`]'s, for every caller):
//! 1. the observers due at the current time run (they see the state after the last
//!    step, so the first pass observes the initial state);
//! 2. the stop condition is asked, and the loop ends when it holds;
//! 3. an interrupt (Ctrl-C) stops the run, after a VTK frame of the current state;
//! 4. the wall velocity laws are evaluated at the current time;
//! 5. one step ([`Scene::step`]); when it fails, the scene is at the last good state,
//!    which is written as a final VTK frame with the history so far;
//! 6. progress is reported, and the history is rewritten every few seconds.
//!
//! After the loop the history is written.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::error::{Error, Result};
use crate::math::Vec2;
use crate::output::Output;
use crate::scene::Scene;
use crate::wall::{WallMotion, WallQuery};

/// When an observer runs: every `interval` seconds of simulated time from `next`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Schedule {
    /// Interval between two observations (s), > 0.
    pub interval: f64,
    /// Simulated time of the next observation (s).
    pub next: f64,
}

impl Schedule {
    /// Every `interval` (s) from `start` (s); the interval must be positive and finite.
    pub fn every(interval: f64, start: f64) -> Result<Schedule> {
        if !(interval > 0.0 && interval.is_finite()) {
            return Err(Error::range(
                "interval",
                interval,
                "allowed (0, inf) s (the time between two observations)",
            ));
        }
        Ok(Schedule {
            interval,
            next: start,
        })
    }

    /// Whether the observer is due at time `t` (s) before a step of `dt` (s), and if so
    /// moves `next` on. Half a step of slack keeps round-off in t from skipping an
    /// observation; the next time is the first multiple of the interval after it
    /// (computed, not stepped to, so that an interval far below dt cannot loop for ever).
    pub fn due(&mut self, t: f64, dt: f64) -> bool {
        let now = t + 0.5 * dt;
        if now < self.next {
            return false;
        }
        let k = ((now - self.next) / self.interval).floor() + 1.0;
        let next = self.next + k * self.interval;
        self.next = if next > now {
            next
        } else {
            now + self.interval
        };
        true
    }
}

/// What a run loop calls, in the order of the module docs. An implementation owns the
/// scene and its output (or reaches them, as the script bindings do through their
/// handles); its errors are its own type, into which the engine's errors convert.
pub trait Experiment {
    type Error;
    /// Runs the observers due now (step 1).
    fn observe(&mut self) -> std::result::Result<(), Self::Error>;
    /// Whether the run is over (step 2).
    fn done(&mut self) -> std::result::Result<bool, Self::Error>;
    /// Stops the run with an error when it was interrupted (step 3).
    fn check_interrupt(&mut self) -> std::result::Result<(), Self::Error>;
    /// Evaluates the wall velocity laws and anything else due before a step (step 4).
    fn before_step(&mut self) -> std::result::Result<(), Self::Error>;
    /// Takes one step (step 5).
    fn step(&mut self) -> std::result::Result<(), Self::Error>;
    /// Reports progress after a step (step 6).
    fn after_step(&mut self) -> std::result::Result<(), Self::Error>;
    /// Writes what the run leaves behind when its condition holds.
    fn finish(&mut self) -> std::result::Result<(), Self::Error>;
}

/// The run loop of the module docs, for any [`Experiment`].
pub fn drive<E: Experiment>(e: &mut E) -> std::result::Result<(), E::Error> {
    loop {
        e.observe()?;
        if e.done()? {
            break;
        }
        e.check_interrupt()?;
        e.before_step()?;
        e.step()?;
        e.after_step()?;
    }
    e.finish()
}

/// After a failed step (the scene is at the last good state): a final VTK frame of that
/// state and the history so far, so that the run loses nothing it had written. Errors
/// while writing are dropped: the step's error is the one to report.
pub fn save_last_good_state(output: &mut Output, scene: &Scene) {
    let _ = output.write_vtk(scene);
    let _ = output.flush();
}

/// A wall velocity (m/s) as a function of the simulated time (s), for
/// `scene.walls[i].motion`.
pub struct TimeLaw<F>(pub F);

impl<F: FnMut(f64) -> Vec2 + Send> WallMotion for TimeLaw<F> {
    fn velocity(&mut self, q: &WallQuery) -> Result<Vec2> {
        Ok((self.0)(q.time))
    }
}

/// An observer of a Rust run: reads the scene, writes to the output.
pub type Observer = Box<dyn FnMut(&Scene, &mut Output) -> Result<()>>;

/// A progress report after each step: (step count, simulated time (s)).
pub type ProgressSink = Box<dyn FnMut(&Scene)>;

/// A scene with its output directory, observers and interrupt flag: an experiment run
/// from Rust. Wall velocity laws are the walls' own (`motion`, e.g. [`TimeLaw`]).
pub struct Run {
    pub scene: Scene,
    pub output: Output,
    observers: Vec<(Schedule, Observer)>,
    interrupt: Option<Arc<AtomicBool>>,
    progress: Option<ProgressSink>,
}

impl Run {
    /// A run of `scene` writing into `output`.
    pub fn new(scene: Scene, output: Output) -> Run {
        Run {
            scene,
            output,
            observers: Vec::new(),
            interrupt: None,
            progress: None,
        }
    }

    /// Calls `f` every `interval` seconds of simulated time (s), from now.
    pub fn every(
        &mut self,
        interval: f64,
        f: impl FnMut(&Scene, &mut Output) -> Result<()> + 'static,
    ) -> Result<()> {
        let s = Schedule::every(interval, self.scene.time)?;
        self.observers.push((s, Box::new(f)));
        Ok(())
    }

    /// Stops the run (with [`Error::Interrupted`]) when `flag` is set, e.g. by a Ctrl-C
    /// handler.
    pub fn interrupt_on(&mut self, flag: Arc<AtomicBool>) {
        self.interrupt = Some(flag);
    }

    /// Calls `f` after every step.
    pub fn on_progress(&mut self, f: impl FnMut(&Scene) + 'static) {
        self.progress = Some(Box::new(f));
    }

    /// Steps until `until(scene)` holds (asked before each step, see the module docs).
    pub fn run_until(&mut self, until: impl FnMut(&Scene) -> bool) -> Result<()> {
        let mut e = RustExperiment { run: self, until };
        drive(&mut e)
    }
}

struct RustExperiment<'a, U> {
    run: &'a mut Run,
    until: U,
}

impl<U: FnMut(&Scene) -> bool> Experiment for RustExperiment<'_, U> {
    type Error = Error;

    fn observe(&mut self) -> Result<()> {
        let r = &mut *self.run;
        let (t, dt) = (r.scene.time, r.scene.step_size.current_dt);
        for (s, f) in r.observers.iter_mut() {
            if s.due(t, dt) {
                f(&r.scene, &mut r.output)?;
            }
        }
        Ok(())
    }

    fn done(&mut self) -> Result<bool> {
        Ok((self.until)(&self.run.scene))
    }

    fn check_interrupt(&mut self) -> Result<()> {
        let r = &mut *self.run;
        if r.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
        {
            save_last_good_state(&mut r.output, &r.scene);
            return Err(Error::Interrupted {
                step: r.scene.step_count,
            });
        }
        Ok(())
    }

    fn before_step(&mut self) -> Result<()> {
        Ok(())
    }

    fn step(&mut self) -> Result<()> {
        let r = &mut *self.run;
        if let Err(e) = r.scene.step() {
            save_last_good_state(&mut r.output, &r.scene);
            return Err(e);
        }
        Ok(())
    }

    fn after_step(&mut self) -> Result<()> {
        let r = &mut *self.run;
        if let Some(p) = r.progress.as_mut() {
            p(&r.scene);
        }
        r.output.maybe_flush()
    }

    fn finish(&mut self) -> Result<()> {
        self.run.output.flush()
    }
}
