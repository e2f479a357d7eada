//! The preparation protocol of a packing (see the `packing` module docs): random
//! sequential addition, then quasi-static compression with bisection until jamming, each
//! step relaxed by FIRE (frictionless discs, `relax`) or by the frictional DEM
//! (`friction`); and its entry points, [`PackingSpec::generate`] and
//! [`PackingSpec::generate_with_info`].

use super::diameters::stratified_diameters;
use super::friction::Dem;
use super::packing::{Disc, Packing, PackingInfo, PackingSpec};
use super::relax::Relax;
use super::soft::{Compressible, RelaxOutcome};
use crate::error::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// First compression step in Φ (-); it grows ×1.5 up to this while the packing is free.
pub(super) const PHI_STEP: f64 = 0.01;

/// Bisection stops when the free and jammed fractions differ by less than this (-).
pub(super) const PHI_BRACKET: f64 = 1e-5;

impl PackingSpec {
    /// Generates the packing (see the `packing` module docs for the protocol).
    pub fn generate(&self) -> Result<Packing> {
        self.generate_with_info().map(|(p, _)| p)
    }

    /// Generates the packing and reports how the preparation went.
    pub fn generate_with_info(&self) -> Result<(Packing, PackingInfo)> {
        self.validate()?;
        generate(self)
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
            RelaxOutcome::Free => {
                free = trial;
                phi = phi_try;
                if jammed.is_none() {
                    step = (1.5 * step).min(PHI_STEP);
                }
            }
            RelaxOutcome::Jammed | RelaxOutcome::Capped => {
                if outcome == RelaxOutcome::Capped {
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

#[cfg(test)]
#[path = "packing_tests.rs"]
mod packing_tests;

#[cfg(test)]
#[path = "friction_tests.rs"]
mod friction_tests;
