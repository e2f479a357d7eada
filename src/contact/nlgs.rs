//! Nonlinear Gauss–Seidel on the Delassus operator (Moreau, Jean; LMGC90's NLGS).
//! Each sweep visits the contacts in order and solves each exactly with the others frozen.
//! The sweep stops when the impulse change ‖Δr‖/‖r‖ falls below the tolerance, or at the
//! iteration cap (reported, never silent).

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
    let nc = contacts.len();
    if nc == 0 {
        return ContactReport {
            converged: true,
            ..Default::default()
        };
    }
    let d = ops.iter().map(|o| o.dims).max().unwrap_or(1);
    // z_b = W_b R_b: each body's contribution to the local velocities.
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
    // Diagonal blocks W_cc.
    let wcc: Vec<[[f64; 2]; 2]> = entries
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
        .collect();
    let omega = settings.relaxation;
    let mut report = ContactReport {
        contacts: nc,
        ..Default::default()
    };
    for it in 1..=settings.max_iterations.max(1) {
        let mut dr2 = 0.0;
        let mut r2 = 0.0;
        for ci in 0..nc {
            let c = &contacts[ci];
            let mut u = c.u_free;
            for en in &entries[ci] {
                for a in 0..d {
                    u[a] += z[en.body][en.block * d + a];
                }
            }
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
            dr2 += delta[0] * delta[0] + delta[1] * delta[1];
            r2 += rn[0] * rn[0] + rn[1] * rn[1];
        }
        report.iterations = it;
        report.residual = if r2 > 0.0 {
            (dr2 / r2).sqrt()
        } else {
            dr2.sqrt()
        };
        if report.residual <= settings.tolerance {
            report.converged = true;
            break;
        }
    }
    report.active = contacts.iter().filter(|c| c.impulse[0] > 0.0).count();
    report
}

#[inline]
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
