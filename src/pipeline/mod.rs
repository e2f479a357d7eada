//! One time step as a pipeline of named stages chosen by the plan (docs/design.md,
//! "Method"). [`Scene::step`] reads like the method: wall motion, particle → grid, contact
//! detection, then Newton iterations of {material, factorise, free velocity, Delassus,
//! contact solve}, and grid → particle. Each stage is a function of [`stages`] and is
//! timed in the scene's counters.
//!
//! Safeguards: every stage boundary is checked for NaN/inf ([`guards`]; the error names
//! step, stage, body and point or node), and a step that fails (Newton or NLGS not
//! converged, a non-finite value, a point volume ≤ 0, a matrix no longer positive
//! definite) is retried from the state before it with half the step, down to
//! `SolverSettings::dt_floor`; the step grows back by ×[`DT_GROWTH`] after
//! `dt_grow_after` easy steps.

mod guards;
mod plan;
mod probe;
pub mod stages;

pub use crate::scene::counters::{Counters, Stage, StepReport, StepTimes};
pub use crate::scene::{StepSize, DT_GROWTH};
pub use plan::Plan;
pub use probe::ContactProblem;

use crate::names::Named;
use std::time::Instant;

use crate::body::Body;
use crate::contact::{solve, Contact, ContactReport, Partner};
use crate::error::{Error, Result};
use crate::math::Vec2;
use crate::mpm::StepParams;
use crate::scene::Scene;
use stages::{DetectionInput, Nodal};

macro_rules! timed {
    ($scene:expr, $stage:expr, $body:expr) => {{
        let t0 = Instant::now();
        let r = $body;
        $scene.counters.add($stage, t0.elapsed());
        r
    }};
}

impl Scene {
    /// Advances the scene by one step of `current_dt` (normally `settings.dt`), retrying
    /// with smaller steps when the step fails (see the module docs). On an error the
    /// scene is left as it was before the step: the last good state.
    pub fn step(&mut self) -> Result<StepReport> {
        let start = Instant::now();
        let dt = self.step_size.next(self.settings.dt);
        if self.bodies.is_empty() {
            self.time += dt;
            self.step_count += 1;
            self.last = StepReport {
                dt,
                ..Default::default()
            };
            return Ok(self.last);
        }
        // Wall velocity laws are evaluated once, at the start of the step; a retried
        // attempt reuses them (a law may keep state, e.g. a force controller).
        if self.plan().walls {
            let time = self.time;
            timed!(self, Stage::WallMotion, {
                for w in self.walls.iter_mut() {
                    w.update_velocity(time)?;
                }
            });
        }
        let (mut report, contacts, dt, retries) = self.attempt_with_retries(dt)?;
        let (dt_max, grow_after) = (self.settings.dt, self.settings.dt_grow_after);
        self.step_size.accepted(dt, retries, dt_max, grow_after);
        if !report.contact.converged {
            self.contact_failures += 1;
        }
        self.accept(contacts, dt);
        report.dt = dt;
        report.retries = retries;
        report.wall_seconds = start.elapsed().as_secs_f64();
        self.last = report;
        Ok(report)
    }

    /// Attempts the step from the current bodies, halving `dt` after each failed attempt
    /// down to the floor; returns the accepted attempt, its dt and the retries. On an
    /// error the bodies are those before the step.
    fn attempt_with_retries(
        &mut self,
        mut dt: f64,
    ) -> Result<(StepReport, Vec<Contact>, f64, usize)> {
        let floor = self.settings.dt_floor();
        let step = self.step_count;
        // The attempt changes only the bodies before it is accepted.
        let saved: Vec<Body> = self.bodies.clone();
        let mut retries = 0usize;
        loop {
            let reason = match self.attempt(dt) {
                Ok((r, c)) if dt <= floor => return Ok((r, c, dt, retries)),
                Ok((r, c)) if r.contact.converged => {
                    // The guard protects the contact geometry the step is linearised on; a
                    // scene without contact partners moves exactly at any speed.
                    let plan = self.plan();
                    let guarded = plan.walls || plan.body_contact;
                    let cell = self.grid.cell;
                    match guards::points_within_a_cell(&self.bodies, &saved, cell, step) {
                        Err(e) if guarded => e,
                        _ => return Ok((r, c, dt, retries)),
                    }
                }
                Ok((r, _)) => Error::NotConverged {
                    step,
                    solver: format!("contact solver \"{}\"", self.settings.contact.solver.name()),
                    iterations: r.contact.iterations,
                    residual: r.contact.residual,
                    tolerance: self.settings.contact.tolerance,
                },
                Err(e) if e.is_step_failure() => e,
                Err(e) => {
                    self.bodies = saved;
                    return Err(e);
                }
            };
            self.bodies.clone_from(&saved);
            if dt <= floor {
                self.step_size.failed_at(dt);
                return Err(Error::StepFailed {
                    step,
                    time: self.time,
                    dt,
                    dt_min: floor,
                    retries,
                    reason: Box::new(reason),
                });
            }
            dt = (0.5 * dt).max(floor);
            retries += 1;
            let cause = reason.step_failure_cause().unwrap_or_default();
            self.step_size.retried(&cause);
        }
    }

    /// Accepts a step of `dt` (s): wall reactions (the force the bodies exert on a wall is
    /// −Σ impulses / h), wall positions, warm-start impulses, time and step count.
    fn accept(&mut self, contacts: Vec<Contact>, dt: f64) {
        for w in self.walls.iter_mut() {
            w.force = Vec2::zeros();
        }
        for c in &contacts {
            if let Partner::Wall { wall } = c.a {
                let imp = c.impulse[0] * c.normal + c.impulse[1] * c.tangent();
                self.walls[wall].force -= imp / dt;
            }
        }
        for w in self.walls.iter_mut() {
            w.advance(dt);
        }
        self.warm.clear();
        for c in &contacts {
            if c.impulse[0] > 0.0 {
                self.warm.insert(c.key(), c.impulse);
            }
        }
        self.contacts = contacts;
        self.time += dt;
        self.step_count += 1;
    }

    /// One attempt at a step of `dt` from the current state: changes the bodies (grid to
    /// particle) and nothing else; returns the report and the contacts with their
    /// impulses for the caller to accept.
    fn attempt(&mut self, dt: f64) -> Result<(StepReport, Vec<Contact>)> {
        let plan = self.plan();
        let p = self.step_params(dt);
        let cell = self.grid.cell;
        let step = self.step_count;
        let gravity = self.gravity_of(&plan);
        timed!(self, Stage::ParticleToGrid, {
            stages::particle_to_grid(
                &mut self.solvers,
                &self.bodies,
                &self.materials,
                cell,
                gravity,
            )
        });
        guards::nodes_finite(&self.solvers, step)?;
        let mut contacts = Vec::new();
        if plan.walls || plan.body_contact {
            let input = self.detection_input(&plan);
            contacts = timed!(self, Stage::ContactDetection, {
                stages::detect_contacts(
                    &self.bodies,
                    &self.solvers,
                    &input,
                    &p,
                    &self.settings.contact,
                )
            });
        }
        let (v, report) = self.newton(&mut contacts, &p, plan.newton, plan.friction)?;
        timed!(self, Stage::GridToParticle, {
            stages::grid_to_particle(&self.solvers, &mut self.bodies, &v, &p, cell)
        });
        guards::points_finite(&self.bodies, step)?;
        Ok((report, contacts))
    }

    /// The body force per unit mass of the step (m/s²): the scene's gravity when the plan
    /// has it, else zero.
    fn gravity_of(&self, plan: &Plan) -> Vec2 {
        if plan.gravity {
            self.gravity
        } else {
            Vec2::zeros()
        }
    }

    /// What contact detection reads besides bodies and solvers: the walls when the plan
    /// has them, body contacts and friction as planned, the warm-start impulses.
    fn detection_input(&self, plan: &Plan) -> DetectionInput<'_> {
        DetectionInput {
            walls: if plan.walls { &self.walls } else { &[] },
            body_contact: plan.body_contact,
            friction: plan.friction,
            body_friction: self.friction,
            cell: self.grid.cell,
            warm: &self.warm,
        }
    }

    /// The Newton iterations of a step: material, convergence check, factorisation,
    /// free velocity and, with contacts, Delassus operator and contact solve; a linear
    /// step (`newton` false) stops after its one exact solve. Returns the final nodal
    /// velocities and the report.
    fn newton(
        &mut self,
        contacts: &mut [Contact],
        p: &StepParams,
        newton: bool,
        friction: bool,
    ) -> Result<(Nodal<Vec2>, StepReport)> {
        let step = self.step_count;
        let dims = if friction { 2 } else { 1 };
        let mut v: Nodal<Vec2> = self.solvers.iter().map(|s| s.v_n.clone()).collect();
        let mut hr: Nodal<Vec2> = self
            .solvers
            .iter()
            .map(|s| vec![Vec2::zeros(); s.nodes.len()])
            .collect();
        let mut report = StepReport::default();
        let mut contact_report = ContactReport {
            converged: true,
            ..Default::default()
        };
        let tol = self.settings.newton_tolerance;
        let max_it = self.settings.newton_max_iterations;
        let mut k = 0usize;
        self.newton_history.clear();
        loop {
            let res = timed!(self, Stage::Material, {
                stages::material(&mut self.solvers, &self.bodies, &self.materials, &v, p)
            });
            guards::residuals_finite(&self.solvers, &res, step)?;
            if k > 0 {
                // Linear step: the first solve was exact; this pass only set the final stresses.
                if !newton {
                    break;
                }
                let rel = stages::newton_residual(&self.solvers, &res, &hr, &v, p);
                report.newton_residual = rel;
                self.newton_history.push(rel);
                if rel <= tol {
                    break;
                }
                if k >= max_it {
                    return Err(Error::NotConverged {
                        step,
                        solver: "Newton".into(),
                        iterations: k,
                        residual: rel,
                        tolerance: tol,
                    });
                }
            }
            timed!(self, Stage::Factorize, {
                stages::factorize(&mut self.solvers, &self.bodies, p, step)
            })?;
            let v_free = timed!(self, Stage::FreeVelocity, {
                stages::free_velocity(&self.solvers, &v, res)
            });
            guards::velocities_finite(&v_free, &self.solvers, step, Stage::FreeVelocity)?;
            if contacts.is_empty() {
                v = v_free;
            } else {
                let (ops, entries) = timed!(self, Stage::Delassus, {
                    stages::delassus_operator(contacts, &self.solvers, &v_free, dims)
                });
                let newton_first = solve::newton_first(&self.last.contact, self.step_count);
                contact_report = timed!(self, Stage::ContactSolve, {
                    stages::contact_solve(
                        contacts,
                        &ops,
                        &entries,
                        &self.settings.contact,
                        newton_first,
                    )
                });
                report.contact_iterations += contact_report.iterations;
                v = stages::apply_impulses(v_free, &ops, &self.solvers, contacts);
                guards::impulses_finite(contacts, step)?;
                guards::velocities_finite(&v, &self.solvers, step, Stage::ContactSolve)?;
                if newton {
                    hr = stages::nodal_impulses(&ops, &self.solvers, contacts);
                }
            }
            k += 1;
            report.newton_iterations = k;
        }
        report.contact = contact_report;
        Ok((v, report))
    }
}

impl Scene {
    /// Takes `steps` steps and returns their mean wall time per step and per stage, for
    /// benches and studies; resets the stage timers first (`counters`).
    pub fn timed_steps(&mut self, steps: usize) -> crate::Result<StepTimes> {
        self.counters = Counters::default();
        let t0 = std::time::Instant::now();
        for _ in 0..steps {
            self.step()?;
        }
        let n = steps.max(1) as f64;
        let step = t0.elapsed().as_secs_f64() / n;
        let stages = Stage::ALL
            .iter()
            .filter(|st| self.counters.calls(**st) > 0)
            .map(|st| (*st, self.counters.seconds(*st) / n))
            .collect();
        Ok(StepTimes { step, stages })
    }
}
