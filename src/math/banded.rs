//! Banded Cholesky factorisation LLᵀ of a symmetric positive definite matrix.
//!
//! A body's iteration matrix couples nodes at most three cells apart (cubic B-splines), so
//! with row-by-row node numbering its half-bandwidth is about 3·(nodes per row)·2 dof. For
//! the small bodies of an assembly (a few hundred unknowns) a dense band is faster than a
//! general sparse factorisation: no ordering or symbolic analysis per step, contiguous
//! dot products. Cost n·b²/2 to factorise, 2·n·b per solve.

/// L stored by rows: row i holds L[i][i−b ..= i] (entries left of column 0 are zero).
#[derive(Clone, Debug, Default)]
pub struct BandedCholesky {
    n: usize,
    b: usize,
    l: Vec<f64>,
}

impl BandedCholesky {
    /// An n×n matrix of half-bandwidth b, all zero, to be filled with [`add`](Self::add).
    pub fn zeros(n: usize, b: usize) -> Self {
        BandedCholesky {
            n,
            b,
            l: vec![0.0; n * (b + 1)],
        }
    }

    pub fn size(&self) -> usize {
        self.n
    }

    pub fn bandwidth(&self) -> usize {
        self.b
    }

    #[inline]
    fn idx(&self, i: usize, k: usize) -> usize {
        i * (self.b + 1) + (k + self.b - i)
    }

    /// A[i][k] += v for k ≤ i ≤ k + b (lower triangle).
    #[inline]
    pub fn add(&mut self, i: usize, k: usize, v: f64) {
        debug_assert!(k <= i && i - k <= self.b);
        let x = self.idx(i, k);
        self.l[x] += v;
    }

    /// Factorises in place (Cholesky–Banachiewicz, row by row). Returns the index of the
    /// first non-positive pivot on failure.
    pub fn factorize(&mut self) -> Result<(), usize> {
        let (n, b) = (self.n, self.b);
        let w = b + 1;
        for i in 0..n {
            let i0 = i.saturating_sub(b);
            for j in i0..=i {
                let k0 = i0.max(j.saturating_sub(b));
                let ri = i * w + (k0 + b - i);
                let rj = j * w + (k0 + b - j);
                let len = j - k0;
                let s = dot(&self.l[ri..ri + len], &self.l[rj..rj + len]);
                let x = i * w + (j + b - i);
                if j == i {
                    let d = self.l[x] - s;
                    if !(d > 0.0) || !d.is_finite() {
                        return Err(i);
                    }
                    self.l[x] = d.sqrt();
                } else {
                    let djj = self.l[j * w + b];
                    self.l[x] = (self.l[x] - s) / djj;
                }
            }
        }
        Ok(())
    }

    /// Solves LLᵀx = y in place.
    pub fn solve_in_place(&self, y: &mut [f64]) {
        let (n, b) = (self.n, self.b);
        let w = b + 1;
        for i in 0..n {
            let k0 = i.saturating_sub(b);
            let r = i * w + (k0 + b - i);
            let s = y[i] - dot(&self.l[r..r + (i - k0)], &y[k0..i]);
            y[i] = s / self.l[i * w + b];
        }
        for i in (0..n).rev() {
            let xi = y[i] / self.l[i * w + b];
            y[i] = xi;
            let k0 = i.saturating_sub(b);
            let r = i * w + (k0 + b - i);
            for (t, k) in (k0..i).enumerate() {
                y[k] -= self.l[r + t] * xi;
            }
        }
    }
}

/// Dot product with four independent partial sums, so the compiler can vectorise it
/// (a single running sum fixes the order of additions and forbids SIMD).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        let k = 4 * c;
        acc[0] += a[k] * b[k];
        acc[1] += a[k + 1] * b[k + 1];
        acc[2] += a[k + 2] * b[k + 2];
        acc[3] += a[k + 3] * b[k + 3];
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for k in 4 * chunks..n {
        s += a[k] * b[k];
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_banded_spd_system() {
        // A = tridiagonal-plus band matrix, diagonally dominant ⇒ SPD.
        let (n, b) = (40, 5);
        let a = |i: usize, k: usize| -> f64 {
            if i == k {
                20.0
            } else if i.abs_diff(k) <= b {
                1.0 / (1.0 + i.abs_diff(k) as f64) + 0.01 * ((i + k) % 3) as f64
            } else {
                0.0
            }
        };
        let mut f = BandedCholesky::zeros(n, b);
        for i in 0..n {
            for k in i.saturating_sub(b)..=i {
                f.add(i, k, a(i, k));
            }
        }
        f.factorize().unwrap();
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut y: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|k| a(i, k) * x[k]).sum())
            .collect();
        f.solve_in_place(&mut y);
        for i in 0..n {
            assert!((y[i] - x[i]).abs() < 1e-12, "{i}: {} vs {}", y[i], x[i]);
        }
    }

    #[test]
    fn rejects_an_indefinite_matrix() {
        let mut f = BandedCholesky::zeros(2, 1);
        f.add(0, 0, 1.0);
        f.add(1, 0, 2.0);
        f.add(1, 1, 1.0);
        assert_eq!(f.factorize(), Err(1));
    }
}
