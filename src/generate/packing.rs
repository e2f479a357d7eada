//! Polydisperse disc packings, prepared like the paper's DEM initial state (§4).
//!
//! # Size distribution
//! Diameters are "uniform by volume fraction" in [d_min, d_max]: every diameter interval
//! of equal width holds the same total particle area. In 2D the area of a disc is ∝ d², so
//! the number density is p(d) ∝ d⁻², with cumulative distribution
//! F(d) = (1/d_min − 1/d) / (1/d_min − 1/d_max) and quantile
//! d(u) = 1 / (1/d_min − u (1/d_min − 1/d_max)). A packing draws its diameters by jittered
//! stratified inverse-CDF sampling (one uniform number in each of the `count` equal
//! probability strata), so even 300 discs follow the law closely (Kolmogorov–Smirnov
//! distance ≤ 1/count); [`sample_diameters`] draws independent samples.
//!
//! # Preparation (protocol)
//! 1. Random sequential addition (RSA), largest disc first, without overlap, in a box at
//!    packing fraction Φ₀ = 0.35 (far below the RSA limit, so it always succeeds quickly).
//! 2. Quasi-static compression of frictionless soft discs without gravity: the box (and
//!    the disc centres, affinely) is shrunk in small steps of Φ; after each step the
//!    harmonic overlap energy U = ½ Σ δ² (discs and the four walls) is minimised with
//!    FIRE (Bitzek et al., PRL 97, 170201, 2006, with the FIRE 2.0 restart of Guénolé
//!    et al. 2020). A cell list / Verlet list finds neighbours.
//! 3. A step after which the overlaps cannot be relaxed (the minimum has U > 0 and the net
//!    forces balance to 10⁻³ of the mean contact force) is *jammed*. The generator then
//!    bisects between the last free state and the first jammed one until they differ by
//!    less than 10⁻⁵ in Φ and returns the last **free** state: it has no overlap above
//!    10⁻⁹ ⟨d⟩ (the "final relaxation"), its force-bearing discs touch to within ~10⁻⁵ ⟨d⟩,
//!    and its fraction is the jamming fraction Φ_J of this protocol (≈ 0.82 for 300 discs
//!    of 2–4 mm in a square box with walls; random close packing in a periodic box would
//!    be ≈ 0.84, walls lower it).
//!
//! # Frictional preparation
//! With `prep_friction` μ > 0 steps 1 and 3 are the same, and step 2 relaxes each
//! compression step by a discrete-element model with Coulomb friction μ between grains
//! (Cundall–Strack tangential springs with sliding, rotating discs, damped dynamics;
//! walls frictionless; see the `friction` module). Jammed then means: overlaps remain
//! and every disc is at rest with its net force and torque/r below 10⁻³ of the mean
//! normal contact force. Friction holds discs with fewer contacts, so Φ_J falls with μ:
//! from ≈ 0.84 towards ≈ 0.77 for 2D polydisperse discs in the jamming literature (e.g.
//! Shundyak, van Hecke & van Saarloos, PRE 75, 010301, 2007; in 3D from 0.64 to 0.55,
//! Silbert, Soft Matter 6, 2918, 2010; Song, Wang & Makse, Nature 453, 629, 2008). μ = 0
//! is the frictionless protocol above, unchanged.
//!
//! With `width: None` the box stays square and the compression is isotropic. With
//! `width: Some(w)` the box is compressed isotropically until it is `w` wide (at Φ =
//! min(target, 0.75), well below jamming) and only the top wall moves on, so just the last
//! few per cent of compaction are uniaxial. Discs never leave the box, and the discs are
//! returned largest first (the RSA order).

use crate::error::{check_range, Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

use super::cells::CellGrid;
pub use super::diameters::{diameter_cdf, diameter_quantile, mean_diameter, sample_diameters};

/// Packing fraction of the RSA start (-). Far below the RSA saturation of ≈ 0.55.
pub(super) const PHI_RSA: f64 = 0.35;

/// Largest fraction reached by isotropic compression when a width is imposed (-).
pub(super) const PHI_ISOTROPIC_MAX: f64 = 0.75;

/// What to generate ([`PackingSpec::generate`]). Lengths in metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackingSpec {
    /// Number of discs (≥ 1).
    pub count: usize,
    /// Smallest diameter (m, > 0).
    pub d_min: f64,
    /// Largest diameter (m, ≥ d_min; equal gives a monodisperse packing).
    pub d_max: f64,
    /// Seed of the ChaCha8 generator: the same spec always gives the same packing.
    pub seed: u64,
    /// Box width (m, ≥ 2 d_max). `None`: a square box, compressed isotropically.
    pub width: Option<f64>,
    /// Compression stops at the first of: jamming, or the packing fraction reaching this
    /// value (-, in (0, 1)). Any value above ≈ 0.86 always gives the jammed packing; a
    /// lower value gives a looser, unjammed packing at exactly that fraction, useful to
    /// start a compaction below its jamming point.
    pub target_fraction: f64,
    /// Coulomb friction coefficient μ between grains during the preparation (-, ≥ 0).
    /// 0: the frictionless protocol above. μ > 0: each compression step is relaxed by a
    /// DEM with tangential springs and Coulomb sliding between grains (frictionless
    /// walls), see the `friction` module; the packing jams looser.
    #[serde(default)]
    pub prep_friction: f64,
}

impl Default for PackingSpec {
    /// The paper's assembly: 300 discs, 2–4 mm, square box, jammed.
    fn default() -> Self {
        PackingSpec {
            count: 300,
            d_min: 2e-3,
            d_max: 4e-3,
            seed: 1,
            width: None,
            target_fraction: 0.9,
            prep_friction: 0.0,
        }
    }
}

impl PackingSpec {
    /// Checks every field and returns a message naming the bad one.
    pub fn validate(&self) -> Result<()> {
        if self.count == 0 || self.count > 1_000_000 {
            return Err(Error::range(
                "count",
                self.count,
                "allowed [1, 1000000] discs",
            ));
        }
        check_range("d_min", self.d_min, Some((0.0, false)), None, "m")?;
        check_range("d_max", self.d_max, Some((0.0, false)), None, "m")?;
        if self.d_min > self.d_max {
            return Err(Error::range(
                "d_min",
                self.d_min,
                &format!("must not exceed d_max = {} m", self.d_max),
            ));
        }
        check_range(
            "target_fraction",
            self.target_fraction,
            Some((0.0, false)),
            Some((1.0, false)),
            "",
        )?;
        check_range(
            "prep_friction",
            self.prep_friction,
            Some((0.0, true)),
            None,
            "(Coulomb coefficient, -)",
        )?;
        if let Some(w) = self.width {
            check_range(
                "width",
                w,
                Some((2.0 * self.d_max, true)),
                None,
                "m (≥ 2 d_max)",
            )?;
            // Height of the box at the end of the isotropic stage: a packing shallower
            // than one large disc cannot be made.
            let (lx, ly) = self.box_at(self.phi_rsa(), mean_disc_area(self) * self.count as f64);
            if ly < self.d_max || lx < self.d_max {
                return Err(Error::Scene(format!(
                    "a box {w} m wide is too wide for {} discs of {}–{} m: the packing \
                     would be less than one disc deep",
                    self.count, self.d_min, self.d_max
                )));
            }
        }
        Ok(())
    }

    pub(super) fn phi_rsa(&self) -> f64 {
        PHI_RSA.min(self.target_fraction)
    }

    fn phi_isotropic(&self) -> f64 {
        PHI_ISOTROPIC_MAX.min(self.target_fraction)
    }

    /// Box (lx, ly) in metres at packing fraction `phi` for total disc area `area`, along
    /// the compression path: square, or isotropic down to `width` then uniaxial.
    pub(super) fn box_at(&self, phi: f64, area: f64) -> (f64, f64) {
        match self.width {
            None => {
                let l = (area / phi).sqrt();
                (l, l)
            }
            Some(w) => {
                let lx = w * (self.phi_isotropic() / phi).sqrt().max(1.0);
                (lx, area / (phi * lx))
            }
        }
    }
}

/// Mean disc area of the law p(d) ∝ d⁻² (m²): E[π d²/4] = π d_min d_max / 4.
fn mean_disc_area(spec: &PackingSpec) -> f64 {
    std::f64::consts::FRAC_PI_4 * spec.d_min * spec.d_max
}

/// How the preparation went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackingInfo {
    /// Whether compression stopped at jamming (`false`: at `target_fraction`).
    pub jammed: bool,
    /// Final packing fraction (-).
    pub fraction: f64,
    /// Bracket [free, jammed] of the jamming fraction (-); equal bounds when not jammed.
    pub bracket: [f64; 2],
    /// Number of energy minimisations (compression steps tried).
    pub minimisations: usize,
    /// FIRE iterations over all minimisations.
    pub iterations: usize,
    /// Minimisations that hit the iteration cap (counted as jammed).
    pub capped: usize,
}

/// One disc (m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Disc {
    /// Centre (m).
    pub center: [f64; 2],
    /// Radius (m).
    pub radius: f64,
}

/// A side of the box.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Side {
    Left,
    Right,
    Bottom,
    Top,
}

/// What a disc touches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Other {
    /// Another disc (index, always greater than the contact's `i`).
    Disc(usize),
    /// A wall of the box.
    Wall(Side),
}

/// A contact or near contact.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackingContact {
    /// Disc index.
    pub i: usize,
    /// The disc or wall it touches.
    pub other: Other,
    /// Unit normal from disc `i` towards the other body.
    pub normal: [f64; 2],
    /// Surface gap (m); negative is an overlap.
    pub gap: f64,
}

/// Coordination statistics of a packing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackingCoordination {
    /// Mean contacts per disc, walls included (-).
    pub mean: f64,
    /// Mean contacts per disc over the discs that are not rattlers (-).
    pub mean_non_rattler: f64,
    /// Discs with fewer than 3 contacts after iterative removal of such discs: in 2D a
    /// frictionless disc needs ≥ 3 contacts to be held.
    pub rattlers: usize,
    /// Contacts (disc–disc and disc–wall, each counted once) between non-rattlers.
    /// A jammed frictionless packing is isostatic: about 2 per non-rattler disc.
    pub backbone_contacts: usize,
}

/// A disc packing in a rectangular box [box_min, box_max] (m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Packing {
    pub discs: Vec<Disc>,
    pub box_min: [f64; 2],
    pub box_max: [f64; 2],
}

impl Packing {
    /// Box width (m).
    pub fn width(&self) -> f64 {
        self.box_max[0] - self.box_min[0]
    }

    /// Box height (m).
    pub fn height(&self) -> f64 {
        self.box_max[1] - self.box_min[1]
    }

    /// Diameters (m), in disc order.
    pub fn diameters(&self) -> Vec<f64> {
        self.discs.iter().map(|d| 2.0 * d.radius).collect()
    }

    /// Total disc area (m², per metre of thickness: m²).
    pub fn disc_area(&self) -> f64 {
        self.discs
            .iter()
            .map(|d| std::f64::consts::PI * d.radius * d.radius)
            .sum()
    }

    /// Packing fraction Φ = disc area / box area (-), overlaps not subtracted.
    pub fn packing_fraction(&self) -> f64 {
        self.disc_area() / (self.width() * self.height())
    }

    /// Largest overlap (m, ≥ 0) between two discs or a disc and a wall; 0 without overlap.
    pub fn max_overlap(&self) -> f64 {
        self.contacts(0.0).iter().fold(0.0f64, |m, c| m.max(-c.gap))
    }

    /// All disc–disc and disc–wall pairs whose gap is below `tol` (m), found with a cell
    /// list. Disc pairs appear once, with `i` < the other index.
    pub fn contacts(&self, tol: f64) -> Vec<PackingContact> {
        let mut out = Vec::new();
        let n = self.discs.len();
        if n == 0 {
            return out;
        }
        let r_max = self.discs.iter().fold(0.0f64, |m, d| m.max(d.radius));
        let reach = 2.0 * r_max + tol.max(0.0);
        let grid = CellGrid::new(
            self.box_min,
            self.width(),
            self.height(),
            reach,
            self.discs.iter().map(|d| d.center),
        );
        for (i, di) in self.discs.iter().enumerate() {
            grid.for_each_near(di.center, |j| {
                if j <= i {
                    return;
                }
                let dj = &self.discs[j];
                let dx = dj.center[0] - di.center[0];
                let dy = dj.center[1] - di.center[1];
                let dist = (dx * dx + dy * dy).sqrt();
                let gap = dist - di.radius - dj.radius;
                if gap < tol && dist > 0.0 {
                    out.push(PackingContact {
                        i,
                        other: Other::Disc(j),
                        normal: [dx / dist, dy / dist],
                        gap,
                    });
                }
            });
            let walls = [
                (Side::Left, di.center[0] - self.box_min[0], [-1.0, 0.0]),
                (Side::Right, self.box_max[0] - di.center[0], [1.0, 0.0]),
                (Side::Bottom, di.center[1] - self.box_min[1], [0.0, -1.0]),
                (Side::Top, self.box_max[1] - di.center[1], [0.0, 1.0]),
            ];
            for (side, dist, normal) in walls {
                let gap = dist - di.radius;
                if gap < tol {
                    out.push(PackingContact {
                        i,
                        other: Other::Wall(side),
                        normal,
                        gap,
                    });
                }
            }
        }
        out
    }

    /// Coordination with contacts defined by gap < `tol` (m), walls counted as contacts.
    pub fn coordination(&self, tol: f64) -> PackingCoordination {
        let n = self.discs.len();
        let contacts = self.contacts(tol);
        let mut count = vec![0usize; n];
        for c in &contacts {
            count[c.i] += 1;
            if let Other::Disc(j) = c.other {
                count[j] += 1;
            }
        }
        let mean = if n == 0 {
            0.0
        } else {
            count.iter().sum::<usize>() as f64 / n as f64
        };
        // Iteratively remove discs with < 3 contacts (a work list over disc neighbours).
        let mut nbrs: Vec<Vec<usize>> = vec![Vec::new(); n];
        for c in &contacts {
            if let Other::Disc(j) = c.other {
                nbrs[c.i].push(j);
                nbrs[j].push(c.i);
            }
        }
        let mut live = vec![true; n];
        let mut k = count.clone();
        let mut todo: Vec<usize> = (0..n).filter(|&i| k[i] < 3).collect();
        while let Some(i) = todo.pop() {
            if !live[i] {
                continue;
            }
            live[i] = false;
            for &j in &nbrs[i] {
                if live[j] {
                    k[j] -= 1;
                    if k[j] < 3 {
                        todo.push(j);
                    }
                }
            }
        }
        let rattlers = live.iter().filter(|l| !**l).count();
        let backbone_contacts = contacts
            .iter()
            .filter(|c| {
                live[c.i]
                    && match c.other {
                        Other::Disc(j) => live[j],
                        Other::Wall(_) => true,
                    }
            })
            .count();
        let kept: usize = (0..n).filter(|&i| live[i]).map(|i| k[i]).sum();
        let mean_non_rattler = if rattlers == n {
            0.0
        } else {
            kept as f64 / (n - rattlers) as f64
        };
        PackingCoordination {
            mean,
            mean_non_rattler,
            rattlers,
            backbone_contacts,
        }
    }

    /// Fabric tensor F = ⟨n ⊗ n⟩ of the disc–disc contact normals with gap < `tol` (m)
    /// (trace 1; ½ I when isotropic). Zero when there is no contact.
    pub fn fabric(&self, tol: f64) -> [[f64; 2]; 2] {
        let mut f = [[0.0; 2]; 2];
        let mut n = 0usize;
        for c in self.contacts(tol) {
            if let Other::Disc(_) = c.other {
                n += 1;
                let [x, y] = c.normal;
                f[0][0] += x * x;
                f[0][1] += x * y;
                f[1][0] += x * y;
                f[1][1] += y * y;
            }
        }
        if n > 0 {
            for row in &mut f {
                for v in row.iter_mut() {
                    *v /= n as f64;
                }
            }
        }
        f
    }

    /// Writes the packing as RON to `path` (written to a temporary file, then renamed).
    pub fn save_ron(&self, path: impl AsRef<Path>) -> Result<()> {
        crate::io::atomic::write_ron_atomic(path, self)
    }

    /// Reads a packing written by [`Packing::save_ron`]; checks that it is usable (finite
    /// values, positive radii, a box of positive size).
    pub fn load_ron(path: impl AsRef<Path>) -> Result<Packing> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let p: Packing =
            ron::from_str(&text).map_err(|e| Error::Format(format!("{}: {e}", path.display())))?;
        let finite = p.box_min.iter().chain(&p.box_max).all(|v| v.is_finite())
            && p.discs.iter().all(|d| {
                d.center.iter().all(|v| v.is_finite()) && d.radius.is_finite() && d.radius > 0.0
            });
        if !finite || p.width() <= 0.0 || p.height() <= 0.0 {
            return Err(Error::Format(format!(
                "{}: packing has a non-finite value, a radius ≤ 0 or an empty box",
                path.display()
            )));
        }
        Ok(p)
    }
}
