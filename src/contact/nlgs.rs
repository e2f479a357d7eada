//! Nonlinear Gauss–Seidel on the Delassus operator (Moreau, Jean; LMGC90's NLGS).
//! Each sweep visits the contacts in order and solves each exactly with the others frozen.
//! The iteration stops when the contact laws hold in velocity: the natural-map residual of
//! every contact, |r − proj_C(r − D⁻¹(u + bias))| scaled by the diagonal D of W to a
//! velocity, falls below the tolerance times the velocity scale of the problem (the
//! largest free velocity or bias), or at the iteration cap (reported, never silent).
//!
//! Why velocities, not impulse changes: boundary markers lie a quarter cell apart, so
//! neighbouring contacts act on nearly the same nodes and W is close to singular. The
//! velocities (and so the motion and every body's total contact force) converge in tens
//! of sweeps, while the split of the impulse among redundant contacts keeps drifting by
//! more than 10⁻⁶ per sweep for thousands of sweeps, without changing the motion.

use super::delassus::{BodyDelassus, Entry};
use super::law::solve_local;
use super::{Contact, ContactReport, ContactSettings};

/// Solves for the impulses (warm-started from `contact.impulse`).
pub fn solve(
    contacts: &mut [Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    settings: &ContactSettings,
) -> ContactReport {
    solve_or_stall(contacts, ops, entries, settings, false)
}

/// Sweeps between two looks at the rate of [`solve_or_stall`].
pub const STALL_WINDOW: usize = 200;

/// How far past its cap a stalling NLGS must project before it gives up.
pub const STALL_MARGIN: f64 = 2.0;

/// [`solve`]; with `give_up_on_stall`, it stops early (not converged) when its rate shows
/// that it cannot converge within its cap. Every [`STALL_WINDOW`] sweeps from the second
/// window on, the best residual so far against the best one window earlier gives a rate
/// per sweep. If at that rate the tolerance lies beyond [`STALL_MARGIN`] times the cap,
/// or the best residual did not fall, it stops. For the `auto` chain, whose next method
/// (Newton) then starts at once rather than after the rest of NLGS's share of the cap.
pub fn solve_or_stall(
    contacts: &mut [Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    settings: &ContactSettings,
    give_up_on_stall: bool,
) -> ContactReport {
    let nc = contacts.len();
    if nc == 0 {
        return ContactReport {
            converged: true,
            ..Default::default()
        };
    }
    let d = ops.iter().map(|o| o.dims).max().unwrap_or(1);
    let mut z = body_velocities(contacts, ops, entries, d);
    let wcc = diagonal_blocks(ops, entries, d);
    let omega = settings.relaxation;
    // Velocity scale: no contact law can be violated by more than this at r = 0.
    let scale = contacts
        .iter()
        .map(|c| c.u_free[0].abs().max(c.u_free[1].abs()).max(c.bias.abs()))
        .fold(0.0, f64::max);
    if scale == 0.0 {
        return ContactReport {
            contacts: nc,
            converged: true,
            ..Default::default()
        };
    }
    let mut report = ContactReport {
        contacts: nc,
        ..Default::default()
    };
    let cap = settings.max_iterations.max(1);
    // The best residual so far, and as it was one window ago.
    let (mut best, mut best_before) = (f64::INFINITY, f64::INFINITY);
    for it in 1..=cap {
        // At the CPU's widest SIMD: the sweep's updates are elementwise, the same at any.
        pulp::Arch::new().dispatch(Sweep {
            contacts,
            ops,
            entries,
            wcc: &wcc,
            z: &mut z,
            d,
            omega,
        });
        report.iterations = it;
        report.residual = velocity_residual(contacts, entries, &z, &wcc, d) / scale;
        if report.residual <= settings.tolerance {
            report.converged = true;
            break;
        }
        best = best.min(report.residual);
        if give_up_on_stall && it % STALL_WINDOW == 0 {
            if it >= 2 * STALL_WINDOW && stalls(best_before, best, settings.tolerance, it, cap) {
                break;
            }
            best_before = best;
        }
    }
    report.active = contacts.iter().filter(|c| c.impulse[0] > 0.0).count();
    report
}

/// Whether a best residual that went from `before` to `now` over the last
/// [`STALL_WINDOW`] sweeps, at sweep `it`, projects to the tolerance beyond
/// [`STALL_MARGIN`] × `cap` sweeps (geometric decrease at that window's rate).
fn stalls(before: f64, now: f64, tolerance: f64, it: usize, cap: usize) -> bool {
    if !(now < before) {
        return true;
    }
    let rate = (now / before).ln() / STALL_WINDOW as f64; // < 0
    let to_go = (tolerance / now).ln() / rate; // sweeps, > 0
    it as f64 + to_go > STALL_MARGIN * cap as f64
}

/// z_b = W_b R_b: each body's contribution to the contacts' local velocities, from the
/// warm-start impulses.
pub(crate) fn body_velocities(
    contacts: &[Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    d: usize,
) -> Vec<Vec<f64>> {
    let mut z: Vec<Vec<f64>> = ops.iter().map(|o| vec![0.0; o.ncols()]).collect();
    for (ci, e) in entries.iter().enumerate() {
        for en in e {
            add_column(
                &mut z[en.body],
                &ops[en.body],
                en.block,
                d,
                contacts[ci].impulse,
            );
        }
    }
    z
}

/// The diagonal blocks W_cc of the Delassus operator (m/s per N·s/m of impulse),
/// with W_tt = 1 for frictionless contacts.
pub(crate) fn diagonal_blocks(
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    d: usize,
) -> Vec<[[f64; 2]; 2]> {
    entries
        .iter()
        .map(|e| {
            let mut w = [[0.0; 2]; 2];
            for en in e {
                let op = &ops[en.body];
                let n = op.ncols();
                for a in 0..d {
                    for b in 0..d {
                        w[a][b] += op.w[(en.block * d + b) * n + en.block * d + a];
                    }
                }
            }
            if d == 1 {
                w[1][1] = 1.0;
            }
            w
        })
        .collect()
}

/// [`sweep`] as a `pulp` operation, compiled once per instruction set with the sweep
/// inlined into each (a closure passed to `dispatch` would stay a separate function,
/// compiled for the baseline instruction set).
struct Sweep<'a> {
    contacts: &'a mut [Contact],
    ops: &'a [BodyDelassus],
    entries: &'a [Vec<Entry>],
    wcc: &'a [[[f64; 2]; 2]],
    z: &'a mut [Vec<f64>],
    d: usize,
    omega: f64,
}

impl pulp::WithSimd for Sweep<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        sweep(
            self.contacts,
            self.ops,
            self.entries,
            self.wcc,
            self.z,
            self.d,
            self.omega,
        )
    }
}

/// One Gauss–Seidel sweep: each contact's local problem solved exactly with the others
/// frozen, over-relaxed by `omega`, its impulse change added to the body velocities.
#[inline(always)]
fn sweep(
    contacts: &mut [Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    wcc: &[[[f64; 2]; 2]],
    z: &mut [Vec<f64>],
    d: usize,
    omega: f64,
) {
    for ci in 0..contacts.len() {
        let c = &contacts[ci];
        let u = local_velocity(c, &entries[ci], z, d);
        let w = wcc[ci];
        let r = c.impulse;
        let q = [
            u[0] - w[0][0] * r[0] - w[0][1] * r[1],
            u[1] - w[1][0] * r[0] - w[1][1] * r[1],
        ];
        let rl = solve_local(q, c.bias, w, c.friction, d == 2);
        let rn = [
            omega * rl[0] + (1.0 - omega) * r[0],
            omega * rl[1] + (1.0 - omega) * r[1],
        ];
        let rn = [rn[0].max(0.0), rn[1]];
        let delta = [rn[0] - r[0], rn[1] - r[1]];
        if delta[0] != 0.0 || delta[1] != 0.0 {
            for en in &entries[ci] {
                add_column(&mut z[en.body], &ops[en.body], en.block, d, delta);
            }
            contacts[ci].impulse = rn;
        }
    }
}

#[inline(always)]
fn add_column(z: &mut [f64], op: &BodyDelassus, block: usize, d: usize, r: [f64; 2]) {
    let n = op.ncols();
    for a in 0..d {
        if r[a] == 0.0 {
            continue;
        }
        let col = &op.w[(block * d + a) * n..(block * d + a + 1) * n];
        for (zi, wi) in z.iter_mut().zip(col) {
            *zi += wi * r[a];
        }
    }
}

/// Largest natural-map residual of the contact laws (m/s): for the normal part
/// |r_n − max(0, r_n − (u_n + bias)/W_nn)|·W_nn, for the tangential part (with friction)
/// |r_t − clamp(r_t − u_t/W_tt, ±μ r_n)|·W_tt. Zero exactly when Signorini and Coulomb
/// hold (Alart–Curnier / natural map of the complementarity problem).
pub(crate) fn velocity_residual(
    contacts: &[Contact],
    entries: &[Vec<Entry>],
    z: &[Vec<f64>],
    wcc: &[[[f64; 2]; 2]],
    d: usize,
) -> f64 {
    let mut worst: f64 = 0.0;
    for (ci, c) in contacts.iter().enumerate() {
        let u = local_velocity(c, &entries[ci], z, d);
        let (wn, r) = (wcc[ci][0][0], c.impulse);
        if wn > 0.0 {
            let rn = (r[0] - (u[0] + c.bias) / wn).max(0.0);
            worst = worst.max((r[0] - rn).abs() * wn);
        }
        if d == 2 {
            let wt = wcc[ci][1][1];
            if wt > 0.0 {
                let lim = c.friction * r[0].max(0.0);
                let rt = (r[1] - u[1] / wt).clamp(-lim, lim);
                worst = worst.max((r[1] - rt).abs() * wt);
            }
        }
    }
    worst
}

/// Current local velocity of a contact: u_free plus every body's W_b R_b at its block.
#[inline]
fn local_velocity(c: &Contact, entries: &[Entry], z: &[Vec<f64>], d: usize) -> [f64; 2] {
    let mut u = c.u_free;
    for en in entries {
        for a in 0..d {
            u[a] += z[en.body][en.block * d + a];
        }
    }
    u
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stall rule: a best residual that does not fall stalls; one falling fast enough
    /// to reach the tolerance within the margin does not; one falling too slowly does.
    #[test]
    fn a_rate_that_cannot_reach_the_tolerance_stalls() {
        let (tol, cap) = (1e-4, 4000);
        assert!(stalls(1e-2, 1e-2, tol, 400, cap), "flat");
        assert!(stalls(1e-2, 2e-2, tol, 400, cap), "rising");
        // A decade per window: two more windows to go, far within the cap.
        assert!(!stalls(1e-1, 1e-2, tol, 400, cap));
        // 1% per window from 1e-2: ln(100)/ln(1/0.99) ≈ 458 windows, far beyond 2 × cap.
        assert!(stalls(1e-2, 0.99e-2, tol, 400, cap));
        // Just inside and just outside the margin: to go = 2·cap − it ± 1 window.
        let go = |sweeps: f64| (tol / 1e-3f64).ln() / sweeps * STALL_WINDOW as f64;
        let before = |sweeps: f64| 1e-3 / go(sweeps).exp();
        let it = 1000;
        let inside = (STALL_MARGIN * cap as f64) - it as f64 - STALL_WINDOW as f64;
        let outside = (STALL_MARGIN * cap as f64) - it as f64 + STALL_WINDOW as f64;
        assert!(!stalls(before(inside), 1e-3, tol, it, cap));
        assert!(stalls(before(outside), 1e-3, tol, it, cap));
    }
}
