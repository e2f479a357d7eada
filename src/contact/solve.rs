//! The contact solve of a step: the method of `ContactSettings::solver` and its
//! fall-backs, all on the same problem (the Delassus operator W, u_free and the Signorini
//! bias) and with the same stopping rule, the velocity residual of [`nlgs`].
//!
//! - `"nlgs"`: nonlinear Gauss–Seidel alone ([`nlgs`]).
//! - `"newton"`: semismooth Newton ([`newton`]), then MPRGP ([`mprgp`]) from Newton's best
//!   iterate if Newton stops without converging, then NLGS for the rest of the cap.
//! - `"mprgp"`: MPRGP, then Newton, then NLGS.
//! - `"auto"` (the default): NLGS for half the iteration cap, or less when its rate shows
//!   that it cannot converge within that half ([`nlgs::solve_or_stall`]); if it has not converged,
//!   Newton from the warm start (not from NLGS's iterate: Newton converges from the warm
//!   start in far fewer iterations, see docs/decisions.md), then MPRGP, then NLGS from the
//!   best iterate so far. Problems that NLGS solves are solved by NLGS alone, exactly as
//!   with `"nlgs"`; those it cannot solve (long steps under slow loading, where the
//!   bodies' compliance couples all contacts) by the methods whose rate does not degrade
//!   with that coupling.
//!
//! `"auto"` remembers the last step ([`newton_first`]): after a step whose NLGS handed
//! over to Newton, the next steps start with Newton (the `"newton"` chain), except every
//! [`NLGS_PROBE_EVERY`]-th step, which runs the whole `"auto"` chain again to see whether
//! NLGS now converges. On a run where NLGS never hands over, every step is NLGS's alone.
//!
//! Every method counts against `max_iterations`: an NLGS sweep, a Newton iteration and an
//! MPRGP product with W each count one. Every method starts from the warm start (Newton
//! converges from it where it fails from another method's iterate, see
//! docs/decisions.md), and the final NLGS from the best iterate of those before it.

use std::ops::ControlFlow;

use super::delassus::{BodyDelassus, Entry};
use super::newton;
use super::problem::{self, Problem};
use super::{nlgs, Contact, ContactReport, ContactSettings, ContactSolver};

/// A method of the chain after NLGS.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Method {
    Newton,
    Mprgp,
}

/// Steps between two `"auto"` steps that try NLGS first while Newton is leading
/// ([`newton_first`]).
pub const NLGS_PROBE_EVERY: u64 = 10;

/// Whether the `"auto"` solve of step `step` starts with Newton: the last step's solve
/// (`last`) needed Newton, because NLGS could not converge within its share, and `step`
/// is not a multiple of [`NLGS_PROBE_EVERY`].
pub fn newton_first(last: &ContactReport, step: u64) -> bool {
    last.newton > 0 && !step.is_multiple_of(NLGS_PROBE_EVERY)
}

/// Solves for the impulses, warm-started with `contact.impulse`, by the method of
/// `settings.solver` (see the module docs).
pub fn solve(
    contacts: &mut [Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    settings: &ContactSettings,
) -> ContactReport {
    solve_with(contacts, ops, entries, settings, false)
}

/// [`solve`]; with `newton_first`, `"auto"` starts with Newton, as `"newton"` does
/// (see [`newton_first`]). The other methods ignore it.
pub fn solve_with(
    contacts: &mut [Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    settings: &ContactSettings,
    newton_first: bool,
) -> ContactReport {
    use Method::*;
    match settings.solver {
        ContactSolver::Nlgs => nlgs::solve(contacts, ops, entries, settings),
        ContactSolver::Newton => chain(contacts, ops, entries, settings, 0, &[Newton, Mprgp]),
        ContactSolver::Mprgp => chain(contacts, ops, entries, settings, 0, &[Mprgp, Newton]),
        ContactSolver::Auto if newton_first => {
            chain(contacts, ops, entries, settings, 0, &[Newton, Mprgp])
        }
        ContactSolver::Auto => {
            let first = settings.max_iterations.max(2) / 2;
            chain(contacts, ops, entries, settings, first, &[Newton, Mprgp])
        }
    }
}

/// NLGS for `nlgs_first` sweeps; if it has not converged, `methods` in turn, each from the
/// warm start, until one converges; then NLGS from the best iterate for what is left of
/// the iteration cap.
fn chain(
    contacts: &mut [Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    settings: &ContactSettings,
    nlgs_first: usize,
    methods: &[Method],
) -> ContactReport {
    let scale = problem::velocity_scale(contacts);
    if contacts.is_empty() || scale == 0.0 {
        return nlgs::solve(contacts, ops, entries, settings);
    }
    let ch = Chain {
        ops,
        entries,
        settings,
        scale,
        cap: settings.max_iterations.max(1),
    };
    let mut report = ContactReport::default();
    // NLGS's iterate and residual, when it ran first.
    let mut after_nlgs: Option<Impulses> = None;
    if nlgs_first > 0 {
        match ch.nlgs_first(contacts, nlgs_first, &mut report) {
            ControlFlow::Break(done) => return done,
            ControlFlow::Continue(after) => after_nlgs = Some(after),
        }
    }
    // The best impulses so far and their residual.
    let mut best: Impulses = match after_nlgs {
        Some(b) => b,
        None => (
            contacts.iter().map(|c| c.impulse).collect(),
            problem::nlgs_residual(contacts, ops, entries) / scale,
        ),
    };
    if let Some(done) = ch.methods(contacts, methods, &mut report, &mut best) {
        return done;
    }
    ch.final_nlgs(contacts, best, report)
}

/// The impulses of all contacts (N·s/m) with their relative residual (-).
type Impulses = (Vec<[f64; 2]>, f64);

/// The data that every stage of [`chain`] shares.
struct Chain<'a> {
    ops: &'a [BodyDelassus],
    entries: &'a [Vec<Entry>],
    settings: &'a ContactSettings,
    /// Velocity scale of the relative residual (m/s).
    scale: f64,
    /// The iteration cap of the whole solve (at least 1).
    cap: usize,
}

impl Chain<'_> {
    /// NLGS for `n` sweeps (at least 1) from the contacts' impulses; with
    /// `give_up_on_stall`, fewer when its rate shows it cannot converge in them
    /// ([`nlgs::solve_or_stall`]).
    fn nlgs_for(
        &self,
        contacts: &mut [Contact],
        n: usize,
        give_up_on_stall: bool,
    ) -> ContactReport {
        nlgs::solve_or_stall(
            contacts,
            self.ops,
            self.entries,
            &ContactSettings {
                max_iterations: n.max(1),
                ..*self.settings
            },
            give_up_on_stall,
        )
    }

    /// The first NLGS stage, `n` sweeps within the cap: breaks with the final report when
    /// NLGS converged or spent the cap; otherwise restores the warm start and continues
    /// with NLGS's iterate and residual.
    fn nlgs_first(
        &self,
        contacts: &mut [Contact],
        n: usize,
        report: &mut ContactReport,
    ) -> ControlFlow<ContactReport, Impulses> {
        let warm: Vec<[f64; 2]> = contacts.iter().map(|c| c.impulse).collect();
        // Stops early when its rate shows it cannot converge within its share.
        let rep = self.nlgs_for(contacts, n.min(self.cap), true);
        report.iterations = rep.iterations;
        if rep.converged || report.iterations >= self.cap {
            return ControlFlow::Break(ContactReport {
                iterations: report.iterations,
                ..rep
            });
        }
        let after = (contacts.iter().map(|c| c.impulse).collect(), rep.residual);
        for (c, imp) in contacts.iter_mut().zip(warm) {
            c.impulse = imp;
        }
        ControlFlow::Continue(after)
    }

    /// `methods` in turn, each from the warm start, within what is left of the cap; the
    /// report of the first whose iterate meets the tolerance, or `None` with `best`
    /// updated to the best iterate.
    fn methods(
        &self,
        contacts: &mut [Contact],
        methods: &[Method],
        report: &mut ContactReport,
        best: &mut Impulses,
    ) -> Option<ContactReport> {
        let problem = Problem::assemble(contacts, self.ops, self.entries, self.scale)?;
        let warm = problem.impulses(contacts);
        for &m in methods {
            let left = self.cap.saturating_sub(report.iterations);
            if left == 0 {
                break;
            }
            let mut r = warm.clone();
            let (iterations, converged) = self.run(&problem, m, &mut r, left, report);
            report.iterations += iterations;
            problem.store(&r, contacts);
            let residual = problem::nlgs_residual(contacts, self.ops, self.entries) / self.scale;
            if converged && residual <= self.settings.tolerance {
                return Some(ContactReport {
                    contacts: contacts.len(),
                    active: problem::active(contacts),
                    residual,
                    converged: true,
                    ..*report
                });
            }
            if residual < best.1 {
                *best = (contacts.iter().map(|c| c.impulse).collect(), residual);
            }
        }
        None
    }

    /// One method from `r` (stacked impulses, N·s/m) with at most `left` iterations, its
    /// own count added to `report`; returns its iterations and whether it converged.
    fn run(
        &self,
        problem: &Problem,
        method: Method,
        r: &mut Vec<f64>,
        left: usize,
        report: &mut ContactReport,
    ) -> (usize, bool) {
        match method {
            Method::Newton => {
                let opts = newton::Options {
                    max_iterations: newton::MAX_ITERATIONS.min(left),
                    ..Default::default()
                };
                let out = problem.iterate(r, self.settings.tolerance, &opts);
                report.newton += out.iterations;
                (out.iterations, out.converged)
            }
            Method::Mprgp => {
                // At most half of what is left, so that the methods after it run.
                let out = problem.mprgp(r, self.settings.tolerance, left.div_ceil(2));
                report.mprgp += out.iterations;
                (out.iterations, out.converged)
            }
        }
    }

    /// The final NLGS from `best` for what is left of the cap, with the counts of
    /// `report`.
    fn final_nlgs(
        &self,
        contacts: &mut [Contact],
        best: Impulses,
        report: ContactReport,
    ) -> ContactReport {
        for (c, imp) in contacts.iter_mut().zip(best.0) {
            c.impulse = imp;
        }
        let left = self.cap.saturating_sub(report.iterations);
        let rep = self.nlgs_for(contacts, left, false);
        ContactReport {
            iterations: report.iterations + rep.iterations,
            newton: report.newton,
            mprgp: report.mprgp,
            ..rep
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Auto leads with Newton after a step that needed Newton, and tries NLGS first again
    /// on every NLGS_PROBE_EVERY-th step and after a step that NLGS solved alone.
    #[test]
    fn auto_leads_with_newton_after_a_hand_over() {
        let handed_over = ContactReport {
            newton: 7,
            ..Default::default()
        };
        let nlgs_alone = ContactReport {
            iterations: 300,
            ..Default::default()
        };
        assert!(newton_first(&handed_over, 11));
        assert!(newton_first(&handed_over, NLGS_PROBE_EVERY + 1));
        assert!(!newton_first(&handed_over, 2 * NLGS_PROBE_EVERY));
        assert!(!newton_first(&nlgs_alone, 11));
        assert!(!newton_first(&ContactReport::default(), 1));
    }
}
