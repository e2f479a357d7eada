//! The frictional preparation protocol (`PackingSpec::prep_friction` μ > 0): the same
//! random sequential addition and stepwise compression with bisection as the
//! frictionless protocol (see the `packing` module docs), but each compression step is
//! relaxed by a discrete-element model of discs with Coulomb friction between grains.
//!
//! # Contact model (Cundall & Strack, Géotechnique 29, 47, 1979)
//! Lengths in units of the mean diameter ⟨d⟩, forces in units of k_n ⟨d⟩, time in units
//! of √(m₀/k_n) with m₀ the mass of a disc of diameter ⟨d⟩ (masses ∝ area, moment of
//! inertia I = ½ m r²).
//! - Normal: linear spring f_n = k_n δ (δ the overlap, k_n = 1), repulsive only.
//! - Tangential: a spring on the elastic tangential displacement ξ, f_t = −k_t ξ with
//!   k_t = [`K_T_RATIO`] k_n (inside the usual range 2/7 … 1 of k_t/k_n). ξ is the
//!   time integral of the relative tangential velocity of the contact points (rotation
//!   included) since the contact formed, and is capped at |ξ| ≤ μ f_n / k_t: the
//!   Coulomb condition |f_t| ≤ μ f_n, with sliding when the cap is reached. ξ is
//!   forgotten when the discs separate.
//! - Each disc has a rotational degree of freedom; the tangential force acting at the
//!   contact point gives the torque r f_t.
//! - Walls are frictionless (normal springs only): the walls of the later compaction
//!   are set separately, and wall friction would add a wall-dependent arching to Φ_J.
//!
//! # Dynamics
//! Damped molecular dynamics (semi-implicit Euler, step [`DT`]) with a background
//! viscous damping −γ m v and −γ I ω on every disc (γ = [`DAMPING`]). FIRE, used by the
//! frictionless protocol, minimises a potential energy; a frictional contact has none
//! (the tangential force depends on the path), so here the relaxation is the physical
//! damped motion of the grains, with the path-dependent springs integrated along it.
//!
//! # Jamming test
//! As in the frictionless protocol: a relaxation ends *free* when no overlap exceeds
//! 10⁻⁹ ⟨d⟩, and *jammed* when overlaps remain and every disc is at rest with its forces
//! balanced: for each disc |F| + γ m |v| and (|τ| + γ I |ω|)/r (net contact force and
//! torque, plus the damping that a moving disc still feels) are below 10⁻³ of the mean
//! normal contact force. Compression then bisects between the last free and first jammed
//! fraction and returns the last free state. Frictional discs can be held by fewer
//! contacts than frictionless ones, so they jam looser; the values measured against μ
//! are in the accuracy notes of the documentation.

use super::soft::{
    near_pairs, Compressible, Overlaps, RelaxOutcome, FREE_OVERLAP, JAMMED_FORCE_RATIO, SKIN,
};
use std::collections::HashMap;

/// Tangential to normal stiffness k_t/k_n (-).
pub(super) const K_T_RATIO: f64 = 0.5;

/// Time step (units of √(m₀/k_n)); the smallest disc (d = ⟨d⟩/1.39 for 2–4 mm) with six
/// contacts has ω ≈ √(6·2/0.52) ≈ 4.8, so ω·DT ≈ 0.5, well inside the limit 2.
pub(super) const DT: f64 = 0.1;

/// Background damping rate γ (units of √(k_n/m₀)): light (damping ratio ≈ 0.04 of a
/// single contact), so that the slow collective modes near jamming are not overdamped.
pub(super) const DAMPING: f64 = 0.1;

/// Iteration cap per relaxation; hitting it counts as jammed (conservative).
pub(super) const DEM_MAX_ITER: usize = 400_000;

/// Soft frictional discs in a box [0, lx] × [0, ly] (units: see the module docs).
#[derive(Clone)]
pub(super) struct Dem {
    pub(super) r: Vec<f64>,
    pub(super) m: Vec<f64>,
    pub(super) x: Vec<[f64; 2]>,
    pub(super) v: Vec<[f64; 2]>,
    pub(super) w: Vec<f64>,
    pub(super) f: Vec<[f64; 2]>,
    pub(super) tq: Vec<f64>,
    pub(super) lx: f64,
    pub(super) ly: f64,
    pub(super) mu: f64,
    r_max: f64,
    pairs: Vec<(u32, u32)>,
    /// Elastic tangential displacement ξ of each pair (0 when not in contact).
    pub(super) xi: Vec<f64>,
    x_built: Vec<[f64; 2]>,
}

/// One disc–disc contact of a DEM state: discs, unit normal i → j, normal and tangential
/// force (units of k_n ⟨d⟩; f_t along t = (−n_y, n_x), acting on i).
#[cfg(test)]
#[derive(Clone, Copy, Debug)]
pub(super) struct DemContact {
    pub(super) i: usize,
    pub(super) j: usize,
    pub(super) fn_: f64,
    pub(super) ft: f64,
}

impl Dem {
    pub(super) fn new(r: Vec<f64>, x: Vec<[f64; 2]>, lx: f64, ly: f64, mu: f64) -> Dem {
        let n = r.len();
        let r_max = r.iter().fold(0.0f64, |m, &v| m.max(v));
        let m = r.iter().map(|r| 4.0 * r * r).collect();
        let mut s = Dem {
            r,
            m,
            x,
            v: vec![[0.0; 2]; n],
            w: vec![0.0; n],
            f: vec![[0.0; 2]; n],
            tq: vec![0.0; n],
            lx,
            ly,
            mu,
            r_max,
            pairs: Vec::new(),
            xi: Vec::new(),
            x_built: Vec::new(),
        };
        s.build_pairs();
        s
    }

    /// Verlet list with skin; tangential displacements of pairs kept across rebuilds.
    fn build_pairs(&mut self) {
        let old: HashMap<(u32, u32), f64> = self
            .pairs
            .iter()
            .zip(&self.xi)
            .filter(|(_, &xi)| xi != 0.0)
            .map(|(&p, &xi)| (p, xi))
            .collect();
        near_pairs(
            &self.x,
            &self.r,
            self.r_max,
            self.lx,
            self.ly,
            &mut self.pairs,
        );
        // Cell order makes the pair order deterministic; sorting keeps it independent
        // of the grid.
        self.pairs.sort_unstable();
        self.xi = self
            .pairs
            .iter()
            .map(|p| old.get(p).copied().unwrap_or(0.0))
            .collect();
        self.x_built.clone_from(&self.x);
    }

    fn maybe_rebuild(&mut self) {
        let lim = 0.25 * SKIN * SKIN;
        let moved = self.x.iter().zip(&self.x_built).any(|(a, b)| {
            let dx = a[0] - b[0];
            let dy = a[1] - b[1];
            dx * dx + dy * dy > lim
        });
        if moved {
            self.build_pairs();
        }
    }

    /// Geometry of pair k: (i, j, unit normal i → j, overlap), `None` without overlap.
    fn pair_geometry(&self, k: usize) -> Option<(usize, usize, [f64; 2], f64)> {
        let (i, j) = (self.pairs[k].0 as usize, self.pairs[k].1 as usize);
        let dx = self.x[j][0] - self.x[i][0];
        let dy = self.x[j][1] - self.x[i][1];
        let d2 = dx * dx + dy * dy;
        let s = self.r[i] + self.r[j];
        if d2 >= s * s {
            return None;
        }
        let dist = d2.sqrt();
        let n = if dist > 1e-12 {
            [dx / dist, dy / dist]
        } else {
            [1.0, 0.0]
        };
        Some((i, j, n, s - dist))
    }

    /// Contact forces and torques into `f`, `tq`. With `dt` > 0 the tangential
    /// displacements first advance by the relative tangential velocity × `dt`.
    pub(super) fn forces(&mut self, dt: f64) -> Overlaps {
        self.f.iter_mut().for_each(|f| *f = [0.0; 2]);
        self.tq.iter_mut().for_each(|t| *t = 0.0);
        let mut st = Overlaps::default();
        let cap = self.mu / K_T_RATIO;
        for k in 0..self.pairs.len() {
            let Some((i, j, n, ov)) = self.pair_geometry(k) else {
                self.xi[k] = 0.0;
                continue;
            };
            let t = [-n[1], n[0]];
            let vt = (self.v[j][0] - self.v[i][0]) * t[0] + (self.v[j][1] - self.v[i][1]) * t[1]
                - (self.w[i] * self.r[i] + self.w[j] * self.r[j]);
            let xi = (self.xi[k] + vt * dt).clamp(-cap * ov, cap * ov);
            self.xi[k] = xi;
            let ft = K_T_RATIO * xi;
            let fx = -ov * n[0] + ft * t[0];
            let fy = -ov * n[1] + ft * t[1];
            self.f[i][0] += fx;
            self.f[i][1] += fy;
            self.f[j][0] -= fx;
            self.f[j][1] -= fy;
            self.tq[i] += self.r[i] * ft;
            self.tq[j] += self.r[j] * ft;
            st.add(ov);
        }
        for i in 0..self.x.len() {
            st.add_walls(self.x[i], self.r[i], self.lx, self.ly, &mut self.f[i]);
        }
        st
    }

    /// Largest out-of-balance of a disc, force and torque/r, damping included (units of
    /// k_n ⟨d⟩).
    pub(super) fn max_residual(&self) -> f64 {
        let mut worst = 0.0f64;
        for i in 0..self.x.len() {
            let (f, v, m, r) = (self.f[i], self.v[i], self.m[i], self.r[i]);
            let fr = (f[0] * f[0] + f[1] * f[1]).sqrt()
                + DAMPING * m * (v[0] * v[0] + v[1] * v[1]).sqrt();
            let tr = (self.tq[i].abs() + DAMPING * 0.5 * m * r * r * self.w[i].abs()) / r;
            worst = worst.max(fr).max(tr);
        }
        worst
    }

    fn classify(&self, st: &Overlaps) -> Option<RelaxOutcome> {
        if st.max_overlap < FREE_OVERLAP {
            Some(RelaxOutcome::Free)
        } else if self.max_residual() < JAMMED_FORCE_RATIO * st.sum / st.contacts as f64 {
            Some(RelaxOutcome::Jammed)
        } else {
            None
        }
    }

    /// One damped semi-implicit Euler step from the forces already in `f`, `tq`.
    fn step(&mut self) {
        let keep = 1.0 - DAMPING * DT;
        for i in 0..self.x.len() {
            let m = self.m[i];
            let inertia = 0.5 * m * self.r[i] * self.r[i];
            for a in 0..2 {
                self.v[i][a] = keep * self.v[i][a] + DT * self.f[i][a] / m;
                self.x[i][a] += DT * self.v[i][a];
            }
            self.w[i] = keep * self.w[i] + DT * self.tq[i] / inertia;
        }
    }

    /// The disc–disc contacts with their forces, as of the last force evaluation.
    #[cfg(test)]
    pub(super) fn contacts(&self) -> Vec<DemContact> {
        (0..self.pairs.len())
            .filter_map(|k| {
                let (i, j, _, ov) = self.pair_geometry(k)?;
                Some(DemContact {
                    i,
                    j,
                    fn_: ov,
                    ft: K_T_RATIO * self.xi[k],
                })
            })
            .collect()
    }
}

impl Compressible for Dem {
    fn box_size(&self) -> (f64, f64) {
        (self.lx, self.ly)
    }

    fn centres(&self) -> &[[f64; 2]] {
        &self.x
    }

    /// Affine map of the box and the centres; velocities and tangential springs kept.
    fn rescale(&mut self, lx: f64, ly: f64) {
        let (sx, sy) = (lx / self.lx, ly / self.ly);
        for x in &mut self.x {
            x[0] *= sx;
            x[1] *= sy;
        }
        self.lx = lx;
        self.ly = ly;
        self.build_pairs();
    }

    /// Damped dynamics from rest until free or jammed (see the module docs).
    fn minimise(&mut self) -> (RelaxOutcome, usize) {
        self.v.iter_mut().for_each(|v| *v = [0.0; 2]);
        self.w.iter_mut().for_each(|w| *w = 0.0);
        let st = self.forces(0.0);
        if let Some(o) = self.classify(&st) {
            return (o, 0);
        }
        for it in 1..=DEM_MAX_ITER {
            self.step();
            self.maybe_rebuild();
            let st = self.forces(DT);
            if let Some(o) = self.classify(&st) {
                return (o, it);
            }
        }
        (RelaxOutcome::Capped, DEM_MAX_ITER)
    }
}
