//! The frictionless relaxation of a compression step (see the `packing` module docs):
//! soft frictionless discs whose harmonic overlap energy is minimised with FIRE.

use super::soft::{
    near_pairs, Compressible, Overlaps, RelaxOutcome, FREE_OVERLAP, JAMMED_FORCE_RATIO, SKIN,
};

/// FIRE iteration cap per minimisation; hitting it counts as jammed (conservative).
pub(super) const FIRE_MAX_ITER: usize = 200_000;

/// Force statistics of one evaluation.
pub(super) struct ForceStats {
    overlaps: Overlaps,
    max_force: f64,
}

/// Soft frictionless discs in a box [0, lx] × [0, ly], lengths in units of the mean
/// diameter, unit stiffness and unit mass.
#[derive(Clone)]
pub(super) struct Relax {
    pub(super) r: Vec<f64>,
    pub(super) x: Vec<[f64; 2]>,
    pub(super) v: Vec<[f64; 2]>,
    pub(super) f: Vec<[f64; 2]>,
    pub(super) lx: f64,
    pub(super) ly: f64,
    pub(super) r_max: f64,
    pub(super) pairs: Vec<(u32, u32)>,
    pub(super) x_built: Vec<[f64; 2]>,
}

impl Relax {
    pub(super) fn new(r: Vec<f64>, x: Vec<[f64; 2]>, lx: f64, ly: f64) -> Relax {
        let n = r.len();
        let r_max = r.iter().fold(0.0f64, |m, &v| m.max(v));
        let mut s = Relax {
            r,
            x,
            v: vec![[0.0; 2]; n],
            f: vec![[0.0; 2]; n],
            lx,
            ly,
            r_max,
            pairs: Vec::new(),
            x_built: Vec::new(),
        };
        s.build_pairs();
        s
    }

    pub(super) fn build_pairs(&mut self) {
        near_pairs(
            &self.x,
            &self.r,
            self.r_max,
            self.lx,
            self.ly,
            &mut self.pairs,
        );
        self.x_built.clone_from(&self.x);
    }

    /// Rebuilds the Verlet list when a disc moved more than half the skin.
    pub(super) fn maybe_rebuild(&mut self) {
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

    pub(super) fn forces(&mut self) -> ForceStats {
        for f in &mut self.f {
            *f = [0.0; 2];
        }
        let mut st = ForceStats {
            overlaps: Overlaps::default(),
            max_force: 0.0,
        };
        for &(i, j) in &self.pairs {
            let (i, j) = (i as usize, j as usize);
            let dx = self.x[j][0] - self.x[i][0];
            let dy = self.x[j][1] - self.x[i][1];
            let d2 = dx * dx + dy * dy;
            let s = self.r[i] + self.r[j];
            if d2 >= s * s {
                continue;
            }
            let dist = d2.sqrt();
            let ov = s - dist;
            let (nx, ny) = if dist > 1e-12 {
                (dx / dist, dy / dist)
            } else {
                (1.0, 0.0)
            };
            self.f[i][0] -= ov * nx;
            self.f[i][1] -= ov * ny;
            self.f[j][0] += ov * nx;
            self.f[j][1] += ov * ny;
            st.overlaps.add(ov);
        }
        for i in 0..self.x.len() {
            st.overlaps
                .add_walls(self.x[i], self.r[i], self.lx, self.ly, &mut self.f[i]);
            let f = self.f[i];
            st.max_force = st.max_force.max((f[0] * f[0] + f[1] * f[1]).sqrt());
        }
        st
    }

    pub(super) fn classify(st: &ForceStats) -> Option<RelaxOutcome> {
        let o = &st.overlaps;
        if o.max_overlap < FREE_OVERLAP {
            Some(RelaxOutcome::Free)
        } else if st.max_force < JAMMED_FORCE_RATIO * o.sum / o.contacts as f64 {
            Some(RelaxOutcome::Jammed)
        } else {
            None
        }
    }

    /// FIRE minimisation of the overlap energy; returns the outcome and the iterations.
    pub(super) fn minimise(&mut self) -> (RelaxOutcome, usize) {
        const DT0: f64 = 0.05;
        const DT_MAX: f64 = 0.25;
        const N_MIN: usize = 5;
        const F_INC: f64 = 1.1;
        const F_DEC: f64 = 0.5;
        const ALPHA0: f64 = 0.1;
        const F_ALPHA: f64 = 0.99;
        for v in &mut self.v {
            *v = [0.0; 2];
        }
        let mut dt = DT0;
        let mut alpha = ALPHA0;
        let mut n_pos = 0usize;
        let st = self.forces();
        if let Some(o) = Self::classify(&st) {
            return (o, 0);
        }
        for it in 1..=FIRE_MAX_ITER {
            let p: f64 = self
                .f
                .iter()
                .zip(&self.v)
                .map(|(f, v)| f[0] * v[0] + f[1] * v[1])
                .sum();
            if p > 0.0 {
                n_pos += 1;
                if n_pos > N_MIN {
                    dt = (dt * F_INC).min(DT_MAX);
                    alpha *= F_ALPHA;
                }
            } else {
                n_pos = 0;
                dt *= F_DEC;
                alpha = ALPHA0;
                for (x, v) in self.x.iter_mut().zip(&mut self.v) {
                    x[0] -= 0.5 * dt * v[0];
                    x[1] -= 0.5 * dt * v[1];
                    *v = [0.0; 2];
                }
            }
            // Semi-implicit Euler with FIRE mixing.
            let mut vv = 0.0;
            let mut ff = 0.0;
            for (v, f) in self.v.iter_mut().zip(&self.f) {
                v[0] += dt * f[0];
                v[1] += dt * f[1];
                vv += v[0] * v[0] + v[1] * v[1];
                ff += f[0] * f[0] + f[1] * f[1];
            }
            if ff > 0.0 {
                let scale = alpha * (vv / ff).sqrt();
                for (v, f) in self.v.iter_mut().zip(&self.f) {
                    v[0] = (1.0 - alpha) * v[0] + scale * f[0];
                    v[1] = (1.0 - alpha) * v[1] + scale * f[1];
                }
            }
            for (x, v) in self.x.iter_mut().zip(&self.v) {
                x[0] += dt * v[0];
                x[1] += dt * v[1];
            }
            self.maybe_rebuild();
            let st = self.forces();
            if let Some(o) = Self::classify(&st) {
                return (o, it);
            }
        }
        (RelaxOutcome::Capped, FIRE_MAX_ITER)
    }

    /// Affine map of the box and the centres to a new box size.
    pub(super) fn rescale(&mut self, lx: f64, ly: f64) {
        let (sx, sy) = (lx / self.lx, ly / self.ly);
        for x in &mut self.x {
            x[0] *= sx;
            x[1] *= sy;
        }
        self.lx = lx;
        self.ly = ly;
        self.build_pairs();
    }
}

impl Compressible for Relax {
    fn box_size(&self) -> (f64, f64) {
        (self.lx, self.ly)
    }
    fn centres(&self) -> &[[f64; 2]] {
        &self.x
    }
    fn rescale(&mut self, lx: f64, ly: f64) {
        Relax::rescale(self, lx, ly)
    }
    fn minimise(&mut self) -> (RelaxOutcome, usize) {
        Relax::minimise(self)
    }
}
