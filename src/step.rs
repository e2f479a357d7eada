//! One time step as a pipeline of named stages chosen by the plan (DESIGN "Method").
//! Reads like the method: wall motion, particle→grid, contact detection, then Newton
//! iterations of {material, factorise, free velocity, Delassus, contact solve}, and
//! grid→particle. Each stage is timed in the scene's counters.

use std::time::Instant;

use rayon::prelude::*;

use crate::contact::{delassus, detect, nlgs, Contact, ContactReport, Partner};
use crate::error::{Error, Result};
use crate::math::Vec2;
use crate::scene::{Scene, Stage, StepReport};

macro_rules! timed {
    ($scene:expr, $stage:expr, $body:expr) => {{
        let t0 = Instant::now();
        let r = $body;
        $scene.counters.add($stage, t0.elapsed());
        r
    }};
}

impl Scene {
    /// Advances the scene by one step of `settings.dt`.
    pub fn step(&mut self) -> Result<StepReport> {
        let start = Instant::now();
        let plan = self.plan();
        let p = self.step_params();
        let cell = self.grid.cell;
        let step = self.step_count;
        if self.bodies.is_empty() {
            self.time += p.dt;
            self.step_count += 1;
            return Ok(StepReport::default());
        }

        if plan.walls {
            let time = self.time;
            timed!(self, Stage::WallMotion, {
                for w in self.walls.iter_mut() {
                    w.update_velocity(time)?;
                }
            });
        }

        let gravity = if plan.gravity {
            self.gravity
        } else {
            Vec2::zeros()
        };
        timed!(self, Stage::ParticleToGrid, {
            self.solvers
                .par_iter_mut()
                .zip(self.bodies.par_iter())
                .for_each(|(s, b)| s.particle_to_grid(b, cell, gravity));
        });

        let mut contacts: Vec<Contact> = Vec::new();
        if plan.walls || plan.body_contact {
            timed!(self, Stage::ContactDetection, {
                if plan.walls {
                    let planes: Vec<_> = self.walls.iter().map(|w| w.plane()).collect();
                    contacts.extend(detect::wall_contacts(
                        &self.bodies,
                        &self.solvers,
                        &planes,
                        cell,
                        &p,
                        &self.settings.contact,
                    ));
                }
                if plan.body_contact {
                    contacts.extend(detect::body_contacts(
                        &self.bodies,
                        &self.solvers,
                        cell,
                        self.friction,
                        &p,
                        &self.settings.contact,
                    ));
                }
                for c in contacts.iter_mut() {
                    if let Some(r) = self.warm.get(&c.key()) {
                        c.impulse = *r;
                        if !plan.friction {
                            c.impulse[1] = 0.0;
                        }
                    }
                }
            });
        }
        let dims = if plan.friction { 2 } else { 1 };

        let mut v: Vec<Vec<Vec2>> = self.solvers.iter().map(|s| s.v_n.clone()).collect();
        let mut hr: Vec<Vec<Vec2>> = self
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
            // Material at the current iterate: trial stresses, tangents and residual.
            let materials = &self.materials;
            let res: Vec<Vec<f64>> = timed!(self, Stage::Material, {
                self.solvers
                    .par_iter_mut()
                    .zip(self.bodies.par_iter())
                    .zip(v.par_iter())
                    .map(|((s, b), vb)| s.residual(b, &materials[b.material], vb, &p))
                    .collect()
            });
            if k > 0 {
                // Linear step: the first solve was exact; this pass only set the final stresses.
                if !plan.newton {
                    break;
                }
                let (mut r2, mut s2) = (0.0, 0.0);
                for (bi, rb) in res.iter().enumerate() {
                    for (i, h) in hr[bi].iter().enumerate() {
                        let rx = rb[2 * i] - h.x;
                        let ry = rb[2 * i + 1] - h.y;
                        r2 += rx * rx + ry * ry;
                        s2 += h.norm_squared();
                    }
                    let sc = self.solvers[bi].residual_scale(&v[bi], &p);
                    s2 += sc * sc;
                }
                let rel = r2.sqrt() / s2.sqrt().max(1e-300);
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
            let bodies = &self.bodies;
            let factor: Result<()> = timed!(self, Stage::Factorize, {
                self.solvers
                    .par_iter_mut()
                    .zip(bodies.par_iter())
                    .map(|(s, b)| s.factorize(b, &p, step))
                    .collect::<Result<()>>()
            });
            factor?;
            // Free velocity: v_free = v − M̂⁻¹ R(v).
            let v_free: Vec<Vec<Vec2>> = timed!(self, Stage::FreeVelocity, {
                self.solvers
                    .par_iter()
                    .zip(v.par_iter())
                    .zip(res.into_par_iter())
                    .map(|((s, vb), mut rb)| {
                        s.solve_in_place(&mut rb, 1);
                        vb.iter()
                            .enumerate()
                            .map(|(i, vi)| vi - Vec2::new(rb[2 * i], rb[2 * i + 1]))
                            .collect()
                    })
                    .collect()
            });
            check_finite(&v_free, step, "free velocity")?;
            if contacts.is_empty() {
                v = v_free;
            } else {
                let (ops, entries) = timed!(self, Stage::Delassus, {
                    let (ops, entries) = delassus::build(&contacts, &self.solvers, dims);
                    delassus::free_velocities(&mut contacts, &v_free, &entries, dims);
                    (ops, entries)
                });
                contact_report = timed!(self, Stage::ContactSolve, {
                    nlgs::solve(&mut contacts, &ops, &entries, &self.settings.contact)
                });
                report.contact_iterations += contact_report.iterations;
                let solvers = &self.solvers;
                let cs = &contacts;
                v = v_free
                    .into_par_iter()
                    .zip(ops.par_iter())
                    .zip(solvers.par_iter())
                    .map(|((mut vb, op), s)| {
                        delassus::apply_impulses(op, cs, s.ndof(), &mut vb);
                        vb
                    })
                    .collect();
                if plan.newton {
                    hr = ops
                        .iter()
                        .zip(&self.solvers)
                        .map(|(op, s)| delassus::nodal_impulses(op, cs, s.nodes.len()))
                        .collect();
                }
            }
            k += 1;
            report.newton_iterations = k;
        }
        if !contact_report.converged {
            self.contact_failures += 1;
        }
        report.contact = contact_report;

        timed!(self, Stage::GridToParticle, {
            self.solvers
                .par_iter()
                .zip(self.bodies.par_iter_mut())
                .zip(v.par_iter())
                .for_each(|((s, b), vb)| s.grid_to_particle(b, vb, &p, cell));
        });
        for (bi, b) in self.bodies.iter().enumerate() {
            for (pi, x) in b.points.position.iter().enumerate() {
                if !(x.x.is_finite() && x.y.is_finite() && b.points.state[pi].stress.is_finite()) {
                    return Err(Error::NonFinite {
                        step,
                        stage: Stage::GridToParticle.name().into(),
                        field: "position or stress".into(),
                        body: bi,
                        point: pi,
                    });
                }
            }
        }

        // Wall reactions: the force the bodies exert on a wall is −Σ impulses / h.
        for w in self.walls.iter_mut() {
            w.force = Vec2::zeros();
        }
        for c in &contacts {
            if let Partner::Wall { wall } = c.a {
                let imp = c.impulse[0] * c.normal + c.impulse[1] * c.tangent();
                self.walls[wall].force -= imp / p.dt;
            }
        }
        for w in self.walls.iter_mut() {
            w.advance(p.dt);
        }
        self.warm.clear();
        for c in &contacts {
            if c.impulse[0] > 0.0 {
                self.warm.insert(c.key(), c.impulse);
            }
        }
        self.contacts = contacts;
        self.time += p.dt;
        self.step_count += 1;
        report.wall_seconds = start.elapsed().as_secs_f64();
        self.last = report;
        Ok(report)
    }
}

fn check_finite(v: &[Vec<Vec2>], step: u64, stage: &str) -> Result<()> {
    for (b, vb) in v.iter().enumerate() {
        if let Some(i) = vb
            .iter()
            .position(|x| !(x.x.is_finite() && x.y.is_finite()))
        {
            return Err(Error::NonFinite {
                step,
                stage: stage.into(),
                field: "nodal velocity".into(),
                body: b,
                point: i,
            });
        }
    }
    Ok(())
}
