//! What the two relaxations of a compression step share, the frictionless one (`relax`)
//! and the frictional one (`friction`): the Verlet list of soft discs in a box and their
//! wall overlaps, the overlap statistics and the tolerances of the free/jammed test, the
//! outcome of a relaxation, and the interface [`Compressible`] that the compression
//! protocol drives. Lengths in units of the mean diameter ⟨d⟩, unit stiffness.

use super::cells::CellGrid;

/// A state is free when no overlap exceeds this (in units of the mean diameter).
pub(super) const FREE_OVERLAP: f64 = 1e-9;

/// A state with overlaps is jammed when the largest net force is below this fraction of
/// the mean contact force (forces are overlaps: unit stiffness).
pub(super) const JAMMED_FORCE_RATIO: f64 = 1e-3;

/// Verlet skin (in units of the mean diameter).
pub(super) const SKIN: f64 = 0.2;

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

/// Result of one energy minimisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum RelaxOutcome {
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

/// A disc state that the compression protocol can drive: the frictionless `relax::Relax`
/// and the frictional `friction::Dem`.
pub(super) trait Compressible: Clone {
    /// Box size (units of the mean diameter).
    fn box_size(&self) -> (f64, f64);
    /// Disc centres (units of the mean diameter).
    fn centres(&self) -> &[[f64; 2]];
    /// Affine map of the box and the centres to a new box size.
    fn rescale(&mut self, lx: f64, ly: f64);
    /// Relaxes the overlaps; returns the outcome and the iterations.
    fn minimise(&mut self) -> (RelaxOutcome, usize);
}
