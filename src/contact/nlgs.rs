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
//!
//! Order of a sweep. A contact's update reads and writes only the impulse of that contact
//! and z_b = W_b R_b of its one or two bodies. Scenes with fewer than 2 × [`PART_BODIES`]
//! bodies in contact sweep the contacts in their own order on one thread. Larger ones cut
//! their bodies into vertical stripes ([`parts_for`], [`solve_in_parts`]) and sweep the
//! contacts inside each stripe on parallel threads, then those between neighbouring
//! stripes in two alternating phases, then any others, as in the domain-decomposed NLGS of
//! LMGC90 and Solfec (Renouf, Dubois and Alart, J. Comput. Appl. Math. 168 (2004)
//! 375–382). The order is fixed by the scene, so the result does not depend on the
//! number of threads.

use std::ops::Range;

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

/// Bodies per part of the sweep order ([`parts_for`]).
pub const PART_BODIES: usize = 128;

/// Most parts of the sweep order ([`parts_for`]).
pub const MAX_PARTS: usize = 8;

/// Contacts below which a phase of the sweep runs on the calling thread alone (a fork-join costs about as much as updating this many contacts).
pub const PARALLEL_CONTACTS: usize = 256;

/// Parts of the sweep order for `bodies` bodies that carry contacts: 1 (every contact in
/// its own order, one thread) below 2 × [`PART_BODIES`], else one per [`PART_BODIES`]
/// bodies, at most [`MAX_PARTS`]. It depends on the scene only, never on the threads.
pub fn parts_for(bodies: usize) -> usize {
    if bodies < 2 * PART_BODIES {
        1
    } else {
        (bodies / PART_BODIES).min(MAX_PARTS)
    }
}

/// [`solve`]; with `give_up_on_stall`, it stops early (not converged) when its rate shows
/// that it cannot converge within its cap. Every [`STALL_WINDOW`] sweeps from the second
/// window on, the best residual so far against the best one window earlier gives a rate
/// per sweep. If at that rate the tolerance lies beyond [`STALL_MARGIN`] times the cap,
/// or the best residual did not fall, it stops. For the `auto` chain, whose next method
/// (Newton) then starts at once rather than after the rest of NLGS's share of the cap.
/// The sweep order has [`parts_for`] parts (see [`solve_in_parts`]).
pub fn solve_or_stall(
    contacts: &mut [Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    settings: &ContactSettings,
    give_up_on_stall: bool,
) -> ContactReport {
    let parts = parts_for(Order::bodies_with_contacts(ops.len(), entries));
    solve_with(contacts, ops, entries, settings, give_up_on_stall, parts)
}

/// [`solve`] with the contacts swept in the order of `parts` parts (clamped to 1 … the
/// number of bodies with contacts), whatever the scene's size. The bodies that carry
/// contacts are sorted by the mean x of their contacts' points (then by index) and cut
/// into `parts` vertical stripes of equal body count. A sweep visits, in each contact's
/// own order within a group: the contacts inside each part (the parts on parallel
/// threads), then those between parts p and p + 1 for even p (in parallel: they share no
/// body), then for odd p, then the rest (bodies in parts further apart) on one thread.
/// Each group touches only the impulses of its contacts and the velocities of its
/// bodies, so this is one Gauss–Seidel sweep in one fixed order: the result is the same
/// on any number of threads. With 1 part it is the contacts' own order.
pub fn solve_in_parts(
    contacts: &mut [Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    settings: &ContactSettings,
    parts: usize,
) -> ContactReport {
    solve_with(contacts, ops, entries, settings, false, parts)
}

fn solve_with(
    contacts: &mut [Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    settings: &ContactSettings,
    give_up_on_stall: bool,
    parts: usize,
) -> ContactReport {
    let nc = contacts.len();
    if nc == 0 {
        return ContactReport {
            converged: true,
            ..Default::default()
        };
    }
    let d = ops.iter().map(|o| o.dims).max().unwrap_or(1);
    let omega = settings.relaxation;
    // Velocity scale: no contact law can be violated by more than this at r = 0.
    let scale = super::problem::velocity_scale(contacts);
    if scale == 0.0 {
        return ContactReport {
            contacts: nc,
            converged: true,
            ..Default::default()
        };
    }
    let mut z = body_velocities(contacts, ops, entries, d);
    let wcc = diagonal_blocks(ops, entries, d);
    let order = Order::new(contacts, entries, &wcc, ops.len(), parts);
    let mut zp = order.gather_velocities(&mut z);
    let mut r: Vec<[f64; 2]> = order.slots.iter().map(|s| contacts[s.ci].impulse).collect();
    let many_threads = rayon::current_num_threads() > 1;
    let arch = pulp::Arch::new();
    let mut report = ContactReport {
        contacts: nc,
        ..Default::default()
    };
    let cap = settings.max_iterations.max(1);
    // The best residual so far, and as it was one window ago.
    let (mut best, mut best_before) = (f64::INFINITY, f64::INFINITY);
    for it in 1..=cap {
        for phase in &order.phases {
            let groups = &order.groups[phase.clone()];
            let size = groups.last().map_or(0, |g| g.slots.end)
                - groups.first().map_or(0, |g| g.slots.start);
            let parallel = many_threads && groups.len() > 1 && size >= PARALLEL_CONTACTS;
            let sw = Phase {
                order: &order,
                ops,
                d,
                omega,
                arch,
            };
            if parallel {
                sw.parallel(groups, &mut r, 0, &mut zp, 0);
            } else {
                for g in groups {
                    sw.group(g, &mut r[g.slots.clone()], &mut zp[g.bodies.clone()]);
                }
            }
        }
        report.iterations = it;
        report.residual = order.residual(&r, &zp, d) / scale;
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
    for (s, ri) in order.slots.iter().zip(&r) {
        contacts[s.ci].impulse = *ri;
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

/// One contact in the sweep order: its index, its data and where it enters the bodies.
struct Slot {
    ci: usize,
    u_free: [f64; 2],
    bias: f64,
    friction: f64,
    /// W_cc.
    w: [[f64; 2]; 2],
    /// Its entries in [`Order::ents`].
    ents: Range<usize>,
}

/// Where a contact enters one body: the body's operator, the contact's column block in
/// it, and the body's place in its group's velocities.
#[derive(Clone, Copy)]
struct Ent {
    op: usize,
    block: usize,
    local: usize,
}

/// Contacts swept together: `slots` in the sweep order; they touch only the body
/// velocities in `bodies` (positions in [`Order::bodies`]).
struct Group {
    slots: Range<usize>,
    bodies: Range<usize>,
}

/// The sweep order of [`solve_in_parts`]: the contacts by group, the groups by phase.
/// Within a phase the groups' slots and bodies are ascending, disjoint ranges.
struct Order {
    slots: Vec<Slot>,
    ents: Vec<Ent>,
    groups: Vec<Group>,
    phases: Vec<Range<usize>>,
    /// The bodies that carry contacts, by part.
    bodies: Vec<usize>,
}

impl Order {
    /// How many of `nbodies` bodies appear in `entries`.
    fn bodies_with_contacts(nbodies: usize, entries: &[Vec<Entry>]) -> usize {
        let mut seen = vec![false; nbodies];
        for en in entries.iter().flatten() {
            if let Some(s) = seen.get_mut(en.body) {
                *s = true;
            }
        }
        seen.iter().filter(|&&s| s).count()
    }

    fn new(
        contacts: &[Contact],
        entries: &[Vec<Entry>],
        wcc: &[[[f64; 2]; 2]],
        nbodies: usize,
        parts: usize,
    ) -> Order {
        // Each body's mean contact x (m) and its number of contact entries.
        let mut sum = vec![(0.0, 0usize); nbodies];
        for (c, e) in contacts.iter().zip(entries) {
            for en in e {
                sum[en.body].0 += c.point.x;
                sum[en.body].1 += 1;
            }
        }
        let mut bodies: Vec<usize> = (0..nbodies).filter(|&b| sum[b].1 > 0).collect();
        let nb = bodies.len();
        let k = parts.clamp(1, nb.max(1));
        if k > 1 {
            let x = |b: usize| sum[b].0 / sum[b].1 as f64;
            bodies.sort_by(|&a, &b| x(a).total_cmp(&x(b)).then(a.cmp(&b)));
        }
        // Part p holds positions start[p] .. start[p + 1].
        let start: Vec<usize> = (0..=k).map(|p| p * nb / k).collect();
        let (mut pos, mut part) = (vec![usize::MAX; nbodies], vec![0; nbodies]);
        for p in 0..k {
            for (i, &b) in bodies.iter().enumerate().take(start[p + 1]).skip(start[p]) {
                pos[b] = i;
                part[b] = p;
            }
        }
        // The groups in sweep order: interiors, even interfaces, odd interfaces, the rest;
        // each with the parts whose bodies it may touch.
        let mut spans: Vec<(usize, usize)> = (0..k).map(|p| (p, p + 1)).collect();
        let mut phases: Vec<Range<usize>> = Vec::with_capacity(4);
        phases.push(0..k);
        for parity in 0..2 {
            let first = spans.len();
            spans.extend((parity..k.saturating_sub(1)).step_by(2).map(|p| (p, p + 2)));
            phases.push(first..spans.len());
        }
        let rest = spans.len();
        spans.push((0, k));
        phases.push(rest..rest + 1);
        let interface = |p: usize| {
            k + if p.is_multiple_of(2) {
                p / 2
            } else {
                k / 2 + p / 2
            }
        };
        let group_of: Vec<usize> = entries
            .iter()
            .map(|e| {
                let lo = e.iter().map(|en| part[en.body]).min().unwrap_or(0);
                let hi = e.iter().map(|en| part[en.body]).max().unwrap_or(0);
                match hi - lo {
                    0 => lo,
                    1 => interface(lo),
                    _ => rest,
                }
            })
            .collect();
        let mut by_group: Vec<usize> = (0..contacts.len()).collect();
        by_group.sort_by_key(|&ci| group_of[ci]); // stable: each contact's own order
        let mut groups: Vec<Group> = spans
            .iter()
            .map(|&(p, q)| Group {
                slots: 0..0,
                bodies: start[p]..start[q],
            })
            .collect();
        let (mut slots, mut ents) = (Vec::with_capacity(contacts.len()), Vec::new());
        for &ci in &by_group {
            let g = &mut groups[group_of[ci]];
            if g.slots.is_empty() {
                g.slots = slots.len()..slots.len();
            }
            g.slots.end += 1;
            let first = ents.len();
            ents.extend(entries[ci].iter().map(|en| Ent {
                op: en.body,
                block: en.block,
                local: pos[en.body] - g.bodies.start,
            }));
            let c = &contacts[ci];
            slots.push(Slot {
                ci,
                u_free: c.u_free,
                bias: c.bias,
                friction: c.friction,
                w: wcc[ci],
                ents: first..ents.len(),
            });
        }
        // Drop the empty groups; the phases keep their ranges over the others.
        let mut kept = Vec::with_capacity(groups.len());
        let mut phase_ranges = Vec::with_capacity(phases.len());
        let mut groups = groups.into_iter();
        for ph in phases {
            let first = kept.len();
            for g in groups.by_ref().take(ph.len()) {
                if !g.slots.is_empty() {
                    kept.push(g);
                }
            }
            if kept.len() > first {
                phase_ranges.push(first..kept.len());
            }
        }
        Order {
            slots,
            ents,
            groups: kept,
            phases: phase_ranges,
            bodies,
        }
    }

    /// The velocities z of the bodies that carry contacts, moved out of `z` in the order
    /// of [`Order::bodies`].
    fn gather_velocities(&self, z: &mut [Vec<f64>]) -> Vec<Vec<f64>> {
        self.bodies
            .iter()
            .map(|&b| std::mem::take(&mut z[b]))
            .collect()
    }

    /// [`velocity_residual`] of the impulses `r` (in slot order) with the velocities `z`
    /// (in body order), on the calling thread: it costs a few percent of a sweep, less
    /// than the fork-join that would share it (docs/decisions.md).
    fn residual(&self, r: &[[f64; 2]], z: &[Vec<f64>], d: usize) -> f64 {
        let mut worst: f64 = 0.0;
        for g in &self.groups {
            let z = &z[g.bodies.clone()];
            for (s, ri) in self.slots[g.slots.clone()].iter().zip(&r[g.slots.clone()]) {
                let u = slot_velocity(s, &self.ents[s.ents.clone()], z, d);
                worst = worst.max(contact_residual(u, *ri, s.bias, s.friction, &s.w, d));
            }
        }
        worst
    }
}

/// What every group of a sweep phase shares.
#[derive(Clone, Copy)]
struct Phase<'a> {
    order: &'a Order,
    ops: &'a [BodyDelassus],
    d: usize,
    omega: f64,
    arch: pulp::Arch,
}

impl Phase<'_> {
    /// `groups` (ascending, disjoint slot and body ranges) on parallel threads, by halves;
    /// `r` holds the impulses from slot `r0` on, `z` the velocities from body `z0` on.
    fn parallel(
        self,
        groups: &[Group],
        r: &mut [[f64; 2]],
        r0: usize,
        z: &mut [Vec<f64>],
        z0: usize,
    ) {
        match groups {
            [] => {}
            [g] => self.group(
                g,
                &mut r[g.slots.start - r0..g.slots.end - r0],
                &mut z[g.bodies.start - z0..g.bodies.end - z0],
            ),
            _ => {
                let (left, right) = groups.split_at(groups.len() / 2);
                let (rs, zs) = (right[0].slots.start, right[0].bodies.start);
                let (rl, rr) = r.split_at_mut(rs - r0);
                let (zl, zr) = z.split_at_mut(zs - z0);
                rayon::join(
                    || self.parallel(left, rl, r0, zl, z0),
                    || self.parallel(right, rr, rs, zr, zs),
                );
            }
        }
    }

    /// One group's sweep at the CPU's widest SIMD (the updates are elementwise, the same
    /// at any width).
    fn group(self, g: &Group, r: &mut [[f64; 2]], z: &mut [Vec<f64>]) {
        self.arch.dispatch(Sweep {
            slots: &self.order.slots[g.slots.clone()],
            ents: &self.order.ents,
            r,
            z,
            ops: self.ops,
            d: self.d,
            omega: self.omega,
        });
    }
}

/// [`sweep`] as a `pulp` operation, compiled once per instruction set with the sweep
/// inlined into each (a closure passed to `dispatch` would stay a separate function,
/// compiled for the baseline instruction set).
struct Sweep<'a> {
    slots: &'a [Slot],
    ents: &'a [Ent],
    r: &'a mut [[f64; 2]],
    z: &'a mut [Vec<f64>],
    ops: &'a [BodyDelassus],
    d: usize,
    omega: f64,
}

impl pulp::WithSimd for Sweep<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        sweep(
            self.slots, self.ents, self.r, self.z, self.ops, self.d, self.omega,
        )
    }
}

/// One Gauss–Seidel sweep over `slots` in order: each contact's local problem solved
/// exactly with the others frozen, over-relaxed by `omega`, its impulse change added to
/// the body velocities `z` (indexed by [`Ent::local`]).
#[inline(always)]
fn sweep(
    slots: &[Slot],
    ents: &[Ent],
    impulses: &mut [[f64; 2]],
    z: &mut [Vec<f64>],
    ops: &[BodyDelassus],
    d: usize,
    omega: f64,
) {
    for (s, impulse) in slots.iter().zip(impulses) {
        let ents = &ents[s.ents.clone()];
        let u = slot_velocity(s, ents, z, d);
        let w = s.w;
        let r = *impulse;
        let q = [
            u[0] - w[0][0] * r[0] - w[0][1] * r[1],
            u[1] - w[1][0] * r[0] - w[1][1] * r[1],
        ];
        let rl = solve_local(q, s.bias, w, s.friction, d == 2);
        let rn = [
            omega * rl[0] + (1.0 - omega) * r[0],
            omega * rl[1] + (1.0 - omega) * r[1],
        ];
        let rn = [rn[0].max(0.0), rn[1]];
        let delta = [rn[0] - r[0], rn[1] - r[1]];
        if delta[0] != 0.0 || delta[1] != 0.0 {
            for en in ents {
                add_column(&mut z[en.local], &ops[en.op], en.block, d, delta);
            }
            *impulse = rn;
        }
    }
}

/// Current local velocity of a slot's contact (m/s): u_free plus each of its bodies'
/// W_b R_b at its block, `z` indexed by [`Ent::local`].
#[inline(always)]
fn slot_velocity(s: &Slot, ents: &[Ent], z: &[Vec<f64>], d: usize) -> [f64; 2] {
    let mut u = s.u_free;
    for en in ents {
        for (a, ua) in u.iter_mut().enumerate().take(d) {
            *ua += z[en.local][en.block * d + a];
        }
    }
    u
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
        worst = worst.max(contact_residual(
            u, c.impulse, c.bias, c.friction, &wcc[ci], d,
        ));
    }
    worst
}

/// [`velocity_residual`] of one contact with local velocity `u` (m/s), impulse `r`,
/// Signorini bias, Coulomb coefficient and diagonal block `w` (the larger of its normal
/// and tangential parts, at least 0).
#[inline]
fn contact_residual(
    u: [f64; 2],
    r: [f64; 2],
    bias: f64,
    friction: f64,
    w: &[[f64; 2]; 2],
    d: usize,
) -> f64 {
    let mut worst: f64 = 0.0;
    let wn = w[0][0];
    if wn > 0.0 {
        let rn = (r[0] - (u[0] + bias) / wn).max(0.0);
        worst = worst.max((r[0] - rn).abs() * wn);
    }
    if d == 2 {
        let wt = w[1][1];
        if wt > 0.0 {
            let lim = friction * r[0].max(0.0);
            let rt = (r[1] - u[1] / wt).clamp(-lim, lim);
            worst = worst.max((r[1] - rt).abs() * wt);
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
