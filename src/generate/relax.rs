//! The preparation protocol of a packing (see the `packing` module docs): random
//! sequential addition, then quasi-static compression of soft frictionless discs, each
//! step relaxed with FIRE, until jamming.

use super::diameters::stratified_diameters;
use super::friction::Dem;
use super::packing::*;
use crate::error::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Packing fraction of the RSA start (-). Far below the RSA saturation of ≈ 0.55.
pub(super) const PHI_RSA: f64 = 0.35;

/// Largest fraction reached by isotropic compression when a width is imposed (-).
pub(super) const PHI_ISOTROPIC_MAX: f64 = 0.75;

/// First compression step in Φ (-); it grows ×1.5 up to this while the packing is free.
pub(super) const PHI_STEP: f64 = 0.01;

/// Bisection stops when the free and jammed fractions differ by less than this (-).
pub(super) const PHI_BRACKET: f64 = 1e-5;

/// A state is free when no overlap exceeds this (in units of the mean diameter).
pub(super) const FREE_OVERLAP: f64 = 1e-9;

/// A state with overlaps is jammed when the largest net force is below this fraction of
/// the mean contact force (forces are overlaps: unit stiffness).
pub(super) const JAMMED_FORCE_RATIO: f64 = 1e-3;

/// Verlet skin (in units of the mean diameter).
pub(super) const SKIN: f64 = 0.2;

/// FIRE iteration cap per minimisation; hitting it counts as jammed (conservative).
pub(super) const FIRE_MAX_ITER: usize = 200_000;

/// The pairs (i, j), i < j, of discs at `x` with radii `r` (largest `r_max`) in the box
/// [0, lx] × [0, ly] whose gap is under [`SKIN`], into `pairs` (cleared first): the Verlet
/// list of a relaxation, found with a cell list (all in the box's unit).
pub(super) fn near_pairs(
    x: &[[f64; 2]],
    r: &[f64],
    r_max: f64,
    lx: f64,
    ly: f64,
    pairs: &mut Vec<(u32, u32)>,
) {
    pairs.clear();
    let reach = 2.0 * r_max + SKIN;
    let grid = CellGrid::new([0.0, 0.0], lx, ly, reach, x.iter().copied());
    for i in 0..x.len() {
        let xi = x[i];
        let ri = r[i];
        grid.for_each_near(xi, |j| {
            if j <= i {
                return;
            }
            let dx = x[j][0] - xi[0];
            let dy = x[j][1] - xi[1];
            let cut = ri + r[j] + SKIN;
            if dx * dx + dy * dy < cut * cut {
                pairs.push((i as u32, j as u32));
            }
        });
    }
}

/// The overlaps of a disc at `x` of radius `r` with the four walls of the box
/// [0, lx] × [0, ly], as (overlap, axis, sign of the wall's push along the axis); an
/// overlap ≤ 0 is no contact (all in the box's unit).
pub(super) fn wall_overlaps(x: [f64; 2], r: f64, lx: f64, ly: f64) -> [(f64, usize, f64); 4] {
    [
        (r - x[0], 0, 1.0),
        (x[0] + r - lx, 0, -1.0),
        (r - x[1], 1, 1.0),
        (x[1] + r - ly, 1, -1.0),
    ]
}

/// Uniform cell list over a box (any unit); points outside are clamped to edge cells.
pub(super) struct CellGrid {
    origin: [f64; 2],
    cell: [f64; 2],
    n: [usize; 2],
    head: Vec<usize>,
    next: Vec<usize>,
}

const NONE: usize = usize::MAX;

impl CellGrid {
    /// Cells at least `reach` wide, so that every point closer than `reach` lies in the
    /// 3×3 block around a point's cell.
    pub(super) fn new(
        origin: [f64; 2],
        lx: f64,
        ly: f64,
        reach: f64,
        points: impl Iterator<Item = [f64; 2]>,
    ) -> CellGrid {
        let reach = reach.max(1e-300);
        let nx = ((lx / reach).floor() as usize).clamp(1, 4096);
        let ny = ((ly / reach).floor() as usize).clamp(1, 4096);
        let mut g = CellGrid {
            origin,
            cell: [lx / nx as f64, ly / ny as f64],
            n: [nx, ny],
            head: vec![NONE; nx * ny],
            next: Vec::new(),
        };
        for (i, p) in points.enumerate() {
            let c = g.cell_of(p);
            g.next.push(g.head[c]);
            g.head[c] = i;
        }
        g
    }

    pub(super) fn index(&self, p: [f64; 2]) -> [usize; 2] {
        let mut ix = [0usize; 2];
        for a in 0..2 {
            let t = ((p[a] - self.origin[a]) / self.cell[a]).floor();
            ix[a] = if t.is_finite() && t > 0.0 {
                (t as usize).min(self.n[a] - 1)
            } else {
                0
            };
        }
        ix
    }

    pub(super) fn cell_of(&self, p: [f64; 2]) -> usize {
        let [x, y] = self.index(p);
        y * self.n[0] + x
    }

    pub(super) fn for_each_near(&self, p: [f64; 2], mut f: impl FnMut(usize)) {
        let [cx, cy] = self.index(p);
        for y in cy.saturating_sub(1)..=(cy + 1).min(self.n[1] - 1) {
            for x in cx.saturating_sub(1)..=(cx + 1).min(self.n[0] - 1) {
                let mut j = self.head[y * self.n[0] + x];
                while j != NONE {
                    f(j);
                    j = self.next[j];
                }
            }
        }
    }
}

/// Result of one energy minimisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Outcome {
    /// Overlaps relaxed away.
    Free,
    /// Overlaps remain in force balance.
    Jammed,
    /// Iteration cap reached (treated as jammed).
    Capped,
}

/// Overlap statistics of one force evaluation (box units): the largest overlap, their sum
/// (the total normal force at unit stiffness) and the number of contacts.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Overlaps {
    pub(super) max_overlap: f64,
    pub(super) sum: f64,
    pub(super) contacts: usize,
}

impl Overlaps {
    /// Counts one contact of overlap `ov`.
    #[inline]
    pub(super) fn add(&mut self, ov: f64) {
        self.max_overlap = self.max_overlap.max(ov);
        self.sum += ov;
        self.contacts += 1;
    }

    /// Adds the wall contacts of the disc at `x` of radius `r` in the box [0, lx] × [0, ly]:
    /// their forces (overlap × unit stiffness, along the wall normal) to `f`, their
    /// overlaps to the statistics.
    #[inline]
    pub(super) fn add_walls(&mut self, x: [f64; 2], r: f64, lx: f64, ly: f64, f: &mut [f64; 2]) {
        for (ov, axis, sign) in wall_overlaps(x, r, lx, ly) {
            if ov > 0.0 {
                f[axis] += sign * ov;
                self.add(ov);
            }
        }
    }
}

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

    pub(super) fn classify(st: &ForceStats) -> Option<Outcome> {
        let o = &st.overlaps;
        if o.max_overlap < FREE_OVERLAP {
            Some(Outcome::Free)
        } else if st.max_force < JAMMED_FORCE_RATIO * o.sum / o.contacts as f64 {
            Some(Outcome::Jammed)
        } else {
            None
        }
    }

    /// FIRE minimisation of the overlap energy; returns the outcome and the iterations.
    pub(super) fn minimise(&mut self) -> (Outcome, usize) {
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
        (Outcome::Capped, FIRE_MAX_ITER)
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

/// Random sequential addition of discs (radii given, largest first) in [0, lx] × [0, ly].
pub(super) fn rsa(r: &[f64], lx: f64, ly: f64, rng: &mut ChaCha8Rng) -> Result<Vec<[f64; 2]>> {
    const ATTEMPTS: usize = 100_000;
    let r_max = r.iter().fold(0.0f64, |m, &v| m.max(v));
    let reach = 2.0 * r_max;
    let nx = ((lx / reach).floor() as usize).clamp(1, 4096);
    let ny = ((ly / reach).floor() as usize).clamp(1, 4096);
    let (cx, cy) = (lx / nx as f64, ly / ny as f64);
    let mut cells: Vec<Vec<usize>> = vec![Vec::new(); nx * ny];
    let mut x: Vec<[f64; 2]> = Vec::with_capacity(r.len());
    for (i, &ri) in r.iter().enumerate() {
        if lx < 2.0 * ri || ly < 2.0 * ri {
            return Err(Error::Scene(format!(
                "disc of diameter {} does not fit the start box {lx} × {ly} (mean diameters)",
                2.0 * ri
            )));
        }
        let mut placed = false;
        for _ in 0..ATTEMPTS {
            let p = [
                rng.random_range(ri..=lx - ri),
                rng.random_range(ri..=ly - ri),
            ];
            let ix = ((p[0] / cx) as usize).min(nx - 1);
            let iy = ((p[1] / cy) as usize).min(ny - 1);
            let mut free = true;
            'search: for yy in iy.saturating_sub(1)..=(iy + 1).min(ny - 1) {
                for xx in ix.saturating_sub(1)..=(ix + 1).min(nx - 1) {
                    for &j in &cells[yy * nx + xx] {
                        let dx = x[j][0] - p[0];
                        let dy = x[j][1] - p[1];
                        let s = ri + r[j];
                        if dx * dx + dy * dy < s * s {
                            free = false;
                            break 'search;
                        }
                    }
                }
            }
            if free {
                cells[iy * nx + ix].push(i);
                x.push(p);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(Error::Scene(format!(
                "random sequential addition could not place disc {i} after {ATTEMPTS} attempts"
            )));
        }
    }
    Ok(x)
}

/// A disc state that the compression protocol can drive: the frictionless [`Relax`] and
/// the frictional `friction::Dem`.
pub(super) trait Compressible: Clone {
    /// Box size (units of the mean diameter).
    fn box_size(&self) -> (f64, f64);
    /// Disc centres (units of the mean diameter).
    fn centres(&self) -> &[[f64; 2]];
    /// Affine map of the box and the centres to a new box size.
    fn rescale(&mut self, lx: f64, ly: f64);
    /// Relaxes the overlaps; returns the outcome and the iterations.
    fn minimise(&mut self) -> (Outcome, usize);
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
    fn minimise(&mut self) -> (Outcome, usize) {
        Relax::minimise(self)
    }
}

/// The start of the protocol: diameters (m), the length unit ⟨d⟩ (m), radii and RSA
/// centres in units of ⟨d⟩, the start box, the total disc area and the spec in units of
/// ⟨d⟩.
pub(super) struct Start {
    pub(super) d: Vec<f64>,
    pub(super) unit: f64,
    pub(super) r: Vec<f64>,
    pub(super) x: Vec<[f64; 2]>,
    pub(super) lx: f64,
    pub(super) ly: f64,
    pub(super) area: f64,
    pub(super) scaled: PackingSpec,
}

/// Diameters and the RSA start; `spec` is already validated.
pub(super) fn start(spec: &PackingSpec) -> Result<Start> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let d = stratified_diameters(spec.count, spec.d_min, spec.d_max, &mut rng);
    let unit = d.iter().sum::<f64>() / d.len() as f64;
    let r: Vec<f64> = d.iter().map(|d| 0.5 * d / unit).collect();
    let area: f64 = r.iter().map(|r| std::f64::consts::PI * r * r).sum();
    // The path in scaled units: the spec's width scaled too.
    let scaled = PackingSpec {
        width: spec.width.map(|w| w / unit),
        ..spec.clone()
    };
    let (lx, ly) = scaled.box_at(scaled.phi_rsa(), area);
    let x = rsa(&r, lx, ly, &mut rng)?;
    Ok(Start {
        d,
        unit,
        r,
        x,
        lx,
        ly,
        area,
        scaled,
    })
}

/// Stepwise compression with bisection (module docs of `packing`): returns the last free
/// state, the first jammed one (if any) and the statistics.
pub(super) fn compress<S: Compressible>(mut free: S, st: &Start) -> (S, Option<S>, PackingInfo) {
    let scaled = &st.scaled;
    let target = scaled.target_fraction;
    let mut phi = scaled.phi_rsa();
    let mut info = PackingInfo {
        jammed: false,
        fraction: phi,
        bracket: [phi, phi],
        minimisations: 0,
        iterations: 0,
        capped: 0,
    };
    // RSA has no overlap; a minimisation is only needed after compression.
    let mut step = PHI_STEP;
    let mut jammed: Option<(f64, S)> = None;
    while phi < target {
        let phi_try = match &jammed {
            Some((hi, _)) => {
                if hi - phi < PHI_BRACKET {
                    break;
                }
                0.5 * (phi + hi)
            }
            None => (phi + step).min(target),
        };
        let mut trial = free.clone();
        let (lx, ly) = scaled.box_at(phi_try, st.area);
        trial.rescale(lx, ly);
        let (outcome, iters) = trial.minimise();
        info.minimisations += 1;
        info.iterations += iters;
        match outcome {
            Outcome::Free => {
                free = trial;
                phi = phi_try;
                if jammed.is_none() {
                    step = (1.5 * step).min(PHI_STEP);
                }
            }
            Outcome::Jammed | Outcome::Capped => {
                if outcome == Outcome::Capped {
                    info.capped += 1;
                }
                jammed = Some((phi_try, trial));
            }
        }
    }
    info.jammed = jammed.is_some();
    info.fraction = phi;
    info.bracket = [phi, jammed.as_ref().map_or(phi, |j| j.0)];
    (free, jammed.map(|j| j.1), info)
}

/// The free state back in metres, checked against an imposed width.
pub(super) fn finish<S: Compressible>(
    spec: &PackingSpec,
    st: &Start,
    free: &S,
    mut info: PackingInfo,
) -> Result<(Packing, PackingInfo)> {
    let unit = st.unit;
    let (flx, fly) = free.box_size();
    if let Some(w) = spec.width {
        if (flx * unit - w).abs() > 1e-9 * w {
            return Err(Error::Scene(format!(
                "the packing jammed at Φ = {:.4} before the box narrowed to width {w} m; \
                 use a larger width",
                info.fraction
            )));
        }
    }
    // Back to metres; keep discs inside the box to rounding (overlaps ≤ 1e-9 ⟨d⟩ remain).
    let (lx, ly) = (flx * unit, fly * unit);
    let discs = free
        .centres()
        .iter()
        .zip(&st.d)
        .map(|(x, &d)| Disc {
            center: [x[0] * unit, x[1] * unit],
            radius: 0.5 * d,
        })
        .collect();
    let packing = Packing {
        discs,
        box_min: [0.0, 0.0],
        box_max: [spec.width.unwrap_or(lx), ly],
    };
    info.fraction = packing.packing_fraction();
    Ok((packing, info))
}

/// The whole protocol; `spec` is already validated. μ = 0: frictionless discs relaxed by
/// FIRE; μ > 0: the frictional DEM of the `friction` module.
pub(super) fn generate(spec: &PackingSpec) -> Result<(Packing, PackingInfo)> {
    let st = start(spec)?;
    if spec.prep_friction > 0.0 {
        let dem = Dem::new(st.r.clone(), st.x.clone(), st.lx, st.ly, spec.prep_friction);
        let (free, _, info) = compress(dem, &st);
        finish(spec, &st, &free, info)
    } else {
        let relax = Relax::new(st.r.clone(), st.x.clone(), st.lx, st.ly);
        let (free, _, info) = compress(relax, &st);
        finish(spec, &st, &free, info)
    }
}
