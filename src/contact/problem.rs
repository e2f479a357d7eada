//! The contact problem of a step in contact space, shared by the methods that work on W
//! as one matrix ([`super::newton`], [`super::mprgp`]): W assembled from the bodies' dense
//! blocks (`BodyDelassus::w`), u_free, the Signorini bias and μ, stacked by contact
//! (index k = d·c + a for component a of contact c, d = 1 frictionless or 2), and the
//! measures of NLGS's stopping rule ([`super::nlgs`]) that every method stops by.

use faer::sparse::{SparseColMat, Triplet};

use super::delassus::{BodyDelassus, Entry};
use super::{nlgs, Contact};

/// Contacts carrying a compressive impulse.
pub(super) fn active(contacts: &[Contact]) -> usize {
    contacts.iter().filter(|c| c.impulse[0] > 0.0).count()
}

/// NLGS's velocity scale: the largest |u_free| or |bias| of the contacts (m/s).
pub fn velocity_scale(contacts: &[Contact]) -> f64 {
    contacts
        .iter()
        .map(|c| c.u_free[0].abs().max(c.u_free[1].abs()).max(c.bias.abs()))
        .fold(0.0, f64::max)
}

/// NLGS's residual (m/s) of the contacts' impulses, computed as NLGS computes it.
pub(super) fn nlgs_residual(
    contacts: &[Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
) -> f64 {
    let d = ops.iter().map(|o| o.dims).max().unwrap_or(1);
    let z = nlgs::body_velocities(contacts, ops, entries, d);
    let wcc = nlgs::diagonal_blocks(ops, entries, d);
    nlgs::velocity_residual(contacts, entries, &z, &wcc, d)
}

/// The contact problem of a step in contact space.
pub struct Problem {
    /// Components per contact: 1 (frictionless) or 2.
    pub(super) dims: usize,
    /// W (m/s per N·s/m), m × m, m = dims × contacts, the pattern of the body blocks
    /// (explicit zeros kept), duplicates summed.
    pub(super) w: SparseColMat<usize, f64>,
    /// W_kk.
    pub(super) diag: Vec<f64>,
    /// u_free, stacked (m/s).
    pub(super) q: Vec<f64>,
    /// Signorini bias of each contact (m/s).
    pub(super) bias: Vec<f64>,
    /// Coulomb coefficient of each contact (-).
    pub(super) mu: Vec<f64>,
    /// Velocity scale of the stopping rule (m/s).
    pub(super) scale: f64,
}

impl Problem {
    /// Sums the bodies' dense blocks into one sparse W. `None` when the operators are not
    /// all of one dimension or a diagonal entry is not positive and finite (NLGS then
    /// solves alone).
    pub fn assemble(
        contacts: &[Contact],
        ops: &[BodyDelassus],
        entries: &[Vec<Entry>],
        scale: f64,
    ) -> Option<Problem> {
        let nc = contacts.len();
        let d = ops.iter().map(|o| o.dims).max().unwrap_or(1);
        if !(1..=2).contains(&d) || entries.len() != nc {
            return None;
        }
        let m = d * nc;
        let nnz: usize = ops.iter().map(|o| o.ncols() * o.ncols()).sum();
        let mut triplets = Vec::with_capacity(nnz);
        for op in ops {
            let n = op.ncols();
            if n == 0 {
                continue;
            }
            if op.dims != d || op.w.len() != n * n {
                return None;
            }
            for (kj, &(cj, _)) in op.blocks.iter().enumerate() {
                for b in 0..d {
                    let col = &op.w[(kj * d + b) * n..(kj * d + b + 1) * n];
                    for (ki, &(ci, _)) in op.blocks.iter().enumerate() {
                        for a in 0..d {
                            triplets.push(Triplet::new(ci * d + a, cj * d + b, col[ki * d + a]));
                        }
                    }
                }
            }
        }
        let w = SparseColMat::<usize, f64>::try_new_from_triplets(m, m, &triplets).ok()?;
        let mut diag = vec![0.0; m];
        {
            let (sym, val) = w.parts();
            let (cp, ri) = (sym.col_ptr(), sym.row_idx());
            for j in 0..m {
                for k in cp[j]..cp[j + 1] {
                    if ri[k] == j {
                        diag[j] = val[k];
                    }
                }
            }
        }
        if diag.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
            return None;
        }
        let q = contacts
            .iter()
            .flat_map(|c| c.u_free[..d].iter().copied())
            .collect();
        Some(Problem {
            dims: d,
            w,
            diag,
            q,
            bias: contacts.iter().map(|c| c.bias).collect(),
            mu: contacts.iter().map(|c| c.friction).collect(),
            scale,
        })
    }

    /// The contacts' impulses, stacked.
    pub fn impulses(&self, contacts: &[Contact]) -> Vec<f64> {
        contacts
            .iter()
            .flat_map(|c| c.impulse[..self.dims].iter().copied())
            .collect()
    }

    /// Writes `r` into the contacts, projected onto the admissible impulses
    /// (r_n ≥ 0, |r_t| ≤ μ r_n).
    pub fn store(&self, r: &[f64], contacts: &mut [Contact]) {
        let d = self.dims;
        for (c, ri) in contacts.iter_mut().zip(r.chunks(d)) {
            let rn = ri[0].max(0.0);
            let rt = if d == 2 {
                let lim = c.friction.max(0.0) * rn;
                ri[1].clamp(-lim, lim)
            } else {
                0.0
            };
            c.impulse = [rn, rt];
        }
    }
}
