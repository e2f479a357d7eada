//! The contact solve of a step: the method of `ContactSettings::solver` and its
//! fall-backs, all on the same problem (the Delassus operator W, u_free and the Signorini
//! bias) and with the same stopping rule, the velocity residual of [`nlgs`].
//!
//! - `"nlgs"`: nonlinear Gauss–Seidel alone ([`nlgs`]).
//! - `"newton"`: semismooth Newton ([`newton`]), then MPRGP ([`mprgp`]) from Newton's best
//!   iterate if Newton stops without converging, then NLGS for the rest of the cap.
//! - `"mprgp"`: MPRGP, then Newton, then NLGS.
//! - `"auto"` (the default): NLGS for half the iteration cap; if it has not converged,
//!   Newton from the warm start (not from NLGS's iterate: Newton converges from the warm
//!   start in far fewer iterations, see docs/decisions.md), then MPRGP, then NLGS from the
//!   best iterate so far. Problems that NLGS solves are solved by NLGS alone, exactly as
//!   with `"nlgs"`; those it cannot solve (long steps under slow loading, where the
//!   bodies' compliance couples all contacts) by the methods whose rate does not degrade
//!   with that coupling.
//!
//! Every method counts against `max_iterations`: an NLGS sweep, a Newton iteration and an
//! MPRGP product with W each count one. Every method starts from the warm start (Newton
//! converges from it where it fails from another method's iterate, see
//! docs/decisions.md), and the final NLGS from the best iterate of those before it.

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

/// Solves for the impulses, warm-started with `contact.impulse`, by the method of
/// `settings.solver` (see the module docs).
pub fn solve(
    contacts: &mut [Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    settings: &ContactSettings,
) -> ContactReport {
    use Method::*;
    match settings.solver {
        ContactSolver::Nlgs => nlgs::solve(contacts, ops, entries, settings),
        ContactSolver::Newton => chain(contacts, ops, entries, settings, 0, &[Newton, Mprgp]),
        ContactSolver::Mprgp => chain(contacts, ops, entries, settings, 0, &[Mprgp, Newton]),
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
    let cap = settings.max_iterations.max(1);
    let mut report = ContactReport::default();
    let nlgs_for = |contacts: &mut [Contact], n: usize| {
        nlgs::solve(
            contacts,
            ops,
            entries,
            &ContactSettings {
                max_iterations: n.max(1),
                ..*settings
            },
        )
    };
    // NLGS's iterate and residual, when it ran first.
    let mut after_nlgs: Option<(Vec<[f64; 2]>, f64)> = None;
    if nlgs_first > 0 {
        let warm: Vec<[f64; 2]> = contacts.iter().map(|c| c.impulse).collect();
        let rep = nlgs_for(contacts, nlgs_first.min(cap));
        report.iterations = rep.iterations;
        if rep.converged || report.iterations >= cap {
            return ContactReport {
                iterations: report.iterations,
                ..rep
            };
        }
        after_nlgs = Some((contacts.iter().map(|c| c.impulse).collect(), rep.residual));
        for (c, imp) in contacts.iter_mut().zip(warm) {
            c.impulse = imp;
        }
    }
    // The best impulses so far and their residual.
    let mut best: (Vec<[f64; 2]>, f64) = match after_nlgs {
        Some(b) => b,
        None => (
            contacts.iter().map(|c| c.impulse).collect(),
            problem::nlgs_residual(contacts, ops, entries) / scale,
        ),
    };
    if let Some(problem) = Problem::assemble(contacts, ops, entries, scale) {
        let warm = problem.impulses(contacts);
        for &m in methods {
            let left = cap.saturating_sub(report.iterations);
            if left == 0 {
                break;
            }
            let mut r = warm.clone();
            let (iterations, converged) = match m {
                Method::Newton => {
                    let opts = newton::Options {
                        max_iterations: newton::MAX_ITERATIONS.min(left),
                        ..Default::default()
                    };
                    let out = problem.iterate(&mut r, settings.tolerance, &opts);
                    report.newton += out.iterations;
                    (out.iterations, out.converged)
                }
                Method::Mprgp => {
                    // At most half of what is left, so that the methods after it run.
                    let out = problem.mprgp(&mut r, settings.tolerance, left.div_ceil(2));
                    report.mprgp += out.iterations;
                    (out.iterations, out.converged)
                }
            };
            report.iterations += iterations;
            problem.store(&r, contacts);
            let residual = problem::nlgs_residual(contacts, ops, entries) / scale;
            if converged && residual <= settings.tolerance {
                return ContactReport {
                    contacts: contacts.len(),
                    active: problem::active(contacts),
                    residual,
                    converged: true,
                    ..report
                };
            }
            if residual < best.1 {
                best = (contacts.iter().map(|c| c.impulse).collect(), residual);
            }
        }
    }
    for (c, imp) in contacts.iter_mut().zip(best.0) {
        c.impulse = imp;
    }
    let left = cap.saturating_sub(report.iterations);
    let rep = nlgs_for(contacts, left);
    ContactReport {
        iterations: report.iterations + rep.iterations,
        newton: report.newton,
        mprgp: report.mprgp,
        ..rep
    }
}
