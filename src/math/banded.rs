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

    /// Sets every entry to zero (same size and bandwidth).
    pub fn clear(&mut self) {
        self.l.iter_mut().for_each(|x| *x = 0.0);
    }

    /// A[i][k] (or L[i][k] once factorised) for k ≤ i ≤ k + b.
    pub fn get(&self, i: usize, k: usize) -> f64 {
        self.l[self.idx(i, k)]
    }

    /// A[i][k] += v for k ≤ i ≤ k + b (lower triangle).
    #[inline]
    pub fn add(&mut self, i: usize, k: usize, v: f64) {
        debug_assert!(k <= i && i - k <= self.b);
        let x = self.idx(i, k);
        self.l[x] += v;
    }

    /// Factorises in place. Returns the index of the first non-positive pivot on failure.
    ///
    /// Right-looking (outer-product) Cholesky in panels of [`PANEL`] columns: the panel's
    /// columns are gathered into contiguous columns and factorised there, then the
    /// trailing band window receives their rank-[`PANEL`] update, [`ROWS`] rows at a time,
    /// down to the panel's last non-zero row only (the profile of the matrix, which for a
    /// disc's row-by-row node numbering is narrower than the band near its top and bottom).
    /// Every entry gets its updates a −= l·l in the same order (column by column) as the
    /// unblocked algorithm, with no reduction, so the result does not depend on the panel
    /// width, the row blocking or the vector width the update runs at (compiled for the
    /// widest SIMD the CPU offers, via `pulp`, without fused multiply-adds).
    pub fn factorize(&mut self) -> Result<(), usize> {
        pulp::Arch::new().dispatch(Factorize(self))
    }

    #[inline(always)]
    fn factorize_panels(&mut self) -> Result<(), usize> {
        let (n, b) = (self.n, self.b);
        let w = b + 1;
        // g[p * h + t] = L[j0 + t][j0 + p]: the panel's columns from the panel's first row
        // to the last row the panel reaches (h = PANEL + b rows), gathered so that the
        // panel's own work runs on contiguous columns.
        let h = PANEL + b;
        let mut g = vec![0.0f64; PANEL * h];
        let l = &mut self.l;
        let mut j0 = 0;
        while j0 < n {
            let j1 = (j0 + PANEL).min(n);
            let np = j1 - j0;
            // Rows j0 ..= imax are the ones the panel's columns reach.
            let imax = (j1 - 1 + b).min(n - 1);
            let rows = imax + 1 - j0;
            for p in 0..np {
                let j = j0 + p;
                let col = &mut g[p * h..p * h + rows];
                for (t, x) in col.iter_mut().enumerate() {
                    let i = j0 + t;
                    *x = if i >= j && i <= j + b {
                        l[i * w + (j + b - i)]
                    } else {
                        0.0
                    };
                }
            }
            // Panel: columns j0..j1, each scaled by its pivot, then applied to the panel's
            // later columns (column j reaches rows up to j + b).
            for p in 0..np {
                let j = j0 + p;
                let d = g[p * h + p];
                if !(d > 0.0) || !d.is_finite() {
                    return Err(j);
                }
                let ljj = d.sqrt();
                g[p * h + p] = ljj;
                let reach = (j + b).min(n - 1) + 1 - j0;
                for x in &mut g[p * h + p + 1..p * h + reach] {
                    *x /= ljj;
                }
                let (done, later) = g.split_at_mut((p + 1) * h);
                let cj = &done[p * h..p * h + reach];
                // Column j reaches row j0 + q only for q < reach (L[k][j] = 0 beyond).
                for q in p + 1..np.min(reach) {
                    let lkj = cj[q];
                    let ck = &mut later[(q - p - 1) * h..(q - p - 1) * h + reach];
                    for (a, lij) in ck[q..].iter_mut().zip(&cj[q..]) {
                        *a -= lij * lkj;
                    }
                }
            }
            for p in 0..np {
                let j = j0 + p;
                for t in p..rows.min(p + b + 1) {
                    let i = j0 + t;
                    l[i * w + (j + b - i)] = g[p * h + t];
                }
            }
            // Trailing window: rows i and columns k in j1 ..= j1 − 1 + b (the panel's
            // reach), k ≤ i, a_ik −= Σ_p L[i][j0+p]·L[k][j0+p] in the order p = 0, 1, …
            // (L[i][j] = 0 beyond the band, i > j + b): c[p] = L[j1 ..][j0 + p].
            // Only rows up to the panel's last non-zero entry receive an update (a
            // profile, not the full band: the rows of a disc's narrower node rows end
            // before the band does); skipping the others skips a −= 0·x.
            let reached = (0..np)
                .filter_map(|p| g[p * h..p * h + rows].iter().rposition(|x| *x != 0.0))
                .max()
                .map_or(0, |t| t + 1);
            if np < reached {
                let rows = reached - np;
                let c: [&[f64]; PANEL] = std::array::from_fn(|p| {
                    if p < np {
                        &g[p * h + np..p * h + np + rows]
                    } else {
                        &[]
                    }
                });
                let mut t = 0;
                if np == PANEL {
                    // Blocks of ROWS rows share the loads of the panel columns over the
                    // columns j1 ..= j1 + t that they all hold.
                    while t + ROWS <= rows {
                        let i = j1 + t;
                        let block = &mut l[i * w..(i + ROWS) * w];
                        let mut it = block.chunks_exact_mut(w);
                        let mut rws: [&mut [f64]; ROWS] =
                            std::array::from_fn(|_| it.next().expect("ROWS rows"));
                        let ci: [[f64; PANEL]; ROWS] =
                            std::array::from_fn(|r| std::array::from_fn(|p| c[p][t + r]));
                        // Row i + r holds column j1 + k at offset j1 + k + b − i − r.
                        rank_panel_update_rows(&mut rws, t, b - t, &ci, &c);
                        t += ROWS;
                    }
                }
                for t in t..rows {
                    let i = j1 + t;
                    // Row i holds columns i − b ..= i; columns j1 ..= i start at j1 + b − i.
                    let row = &mut l[i * w + (j1 + b - i)..i * w + b + 1];
                    if np == PANEL {
                        let ci: [f64; PANEL] = std::array::from_fn(|p| c[p][t]);
                        let cols: [&[f64]; PANEL] = std::array::from_fn(|p| &c[p][..t + 1]);
                        rank_panel_update(row, &ci, &cols);
                    } else {
                        for p in 0..np {
                            let cip = c[p][t];
                            for (a, ck) in row.iter_mut().zip(&c[p][..t + 1]) {
                                *a -= cip * ck;
                            }
                        }
                    }
                }
            }
            j0 = j1;
        }
        Ok(())
    }

    /// Solves LLᵀx = y in place.
    pub fn solve_in_place(&self, y: &mut [f64]) {
        pulp::Arch::new().dispatch(Substitution {
            f: self,
            y,
            forward_from: Some(0),
            backward: true,
        })
    }

    /// Solves L z = y in place, for a y whose entries before `start` are zero (the result
    /// is zero there too, and the substitution starts at `start`).
    pub fn forward_in_place(&self, y: &mut [f64], start: usize) {
        pulp::Arch::new().dispatch(Substitution {
            f: self,
            y,
            forward_from: Some(start),
            backward: false,
        })
    }

    /// [`forward_in_place`](Self::forward_in_place), inlined into the caller's instruction
    /// set (for callers that dispatch themselves).
    #[inline(always)]
    fn forward_impl(&self, y: &mut [f64], start: usize) {
        self.forward_rows(y, start, start..self.n);
    }

    /// Rows `rows` of the forward substitution of a y that is zero before `start`.
    #[inline(always)]
    fn forward_rows(&self, y: &mut [f64], start: usize, rows: std::ops::Range<usize>) {
        let b = self.b;
        let w = b + 1;
        for i in rows {
            let k0 = i.saturating_sub(b).max(start);
            let r = i * w + (k0 + b - i);
            let s = y[i] - dot(&self.l[r..r + (i - k0)], &y[k0..i]);
            y[i] = s / self.l[i * w + b];
        }
    }

    /// [`forward_in_place`](Self::forward_in_place) for the columns of `z` (n × m,
    /// column-major), column c zero before `starts[c]`. Columns of similar start are
    /// substituted [`COLUMNS`] at a time, their dot products interleaved so that they
    /// do not wait on one another; each column's sums are those of
    /// [`forward_in_place`](Self::forward_in_place), in the same order, so the result
    /// is the same to the bit.
    pub fn forward_columns(&self, z: &mut [f64], starts: &[usize]) {
        pulp::Arch::new().dispatch(ForwardColumns { f: self, z, starts })
    }

    #[inline(always)]
    fn forward_columns_impl(&self, z: &mut [f64], starts: &[usize]) {
        let n = self.n;
        if n == 0 {
            return;
        }
        let mut order: Vec<usize> = (0..starts.len()).collect();
        order.sort_by_key(|&c| starts[c]);
        let mut cols: Vec<Option<&mut [f64]>> = z.chunks_mut(n).map(Some).collect();
        for group in order.chunks(COLUMNS) {
            if group.len() < COLUMNS {
                for &c in group {
                    let y = cols[c].take().expect("column once");
                    self.forward_impl(y, starts[c]);
                }
                continue;
            }
            let mut ys: [&mut [f64]; COLUMNS] =
                std::array::from_fn(|g| cols[group[g]].take().expect("column once"));
            let st: [usize; COLUMNS] = std::array::from_fn(|g| starts[group[g]]);
            let last = st.iter().copied().max().unwrap_or(0).min(n);
            for g in 0..COLUMNS {
                self.forward_rows(ys[g], st[g], st[g]..last);
            }
            for i in last..n {
                self.forward_row_columns(&mut ys, &st, i);
            }
        }
    }

    /// Row i of the forward substitution of [`COLUMNS`] columns at once (every column's
    /// start at or before i): [`dot`]'s four partial sums per column, interleaved.
    #[inline(always)]
    fn forward_row_columns(&self, ys: &mut [&mut [f64]; COLUMNS], st: &[usize; COLUMNS], i: usize) {
        let b = self.b;
        let w = b + 1;
        let k0: [usize; COLUMNS] = std::array::from_fn(|g| i.saturating_sub(b).max(st[g]));
        let len: [usize; COLUMNS] = std::array::from_fn(|g| i - k0[g]);
        let chunks: [usize; COLUMNS] = std::array::from_fn(|g| len[g] / 4);
        let common = chunks.iter().copied().min().unwrap_or(0);
        let s: [f64; COLUMNS] = {
            let a: [&[f64]; COLUMNS] = std::array::from_fn(|g| {
                let r = i * w + (k0[g] + b - i);
                &self.l[r..r + len[g]]
            });
            let y: [&[f64]; COLUMNS] = std::array::from_fn(|g| &ys[g][k0[g]..i]);
            let (mut c0, mut c1, mut c2, mut c3) =
                ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
            let m = 4 * common;
            let it = a[0][..m]
                .chunks_exact(4)
                .zip(y[0][..m].chunks_exact(4))
                .zip(a[1][..m].chunks_exact(4).zip(y[1][..m].chunks_exact(4)))
                .zip(a[2][..m].chunks_exact(4).zip(y[2][..m].chunks_exact(4)))
                .zip(a[3][..m].chunks_exact(4).zip(y[3][..m].chunks_exact(4)));
            for ((((a0, y0), (a1, y1)), (a2, y2)), (a3, y3)) in it {
                for e in 0..4 {
                    c0[e] += a0[e] * y0[e];
                    c1[e] += a1[e] * y1[e];
                    c2[e] += a2[e] * y2[e];
                    c3[e] += a3[e] * y3[e];
                }
            }
            let acc = [c0, c1, c2, c3];
            std::array::from_fn(|g| {
                let (ag, yg) = (a[g], y[g]);
                let mut ac = acc[g];
                for t in common..chunks[g] {
                    for e in 0..4 {
                        ac[e] += ag[4 * t + e] * yg[4 * t + e];
                    }
                }
                let mut s = (ac[0] + ac[1]) + (ac[2] + ac[3]);
                for k in 4 * chunks[g]..len[g] {
                    s += ag[k] * yg[k];
                }
                s
            })
        };
        let d = self.l[i * w + b];
        for g in 0..COLUMNS {
            ys[g][i] = (ys[g][i] - s[g]) / d;
        }
    }

    /// Solves Lᵀ x = z in place.
    pub fn backward_in_place(&self, y: &mut [f64]) {
        pulp::Arch::new().dispatch(Substitution {
            f: self,
            y,
            forward_from: None,
            backward: true,
        })
    }

    #[inline(always)]
    fn backward_impl(&self, y: &mut [f64]) {
        let (n, b) = (self.n, self.b);
        let w = b + 1;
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

// The `pulp` operations below are compiled once per instruction set, each body inlined
// into each (`#[inline(always)]` on `with_simd` and on the functions it calls). A closure
// passed to `dispatch` is not: its call shim stays a separate function, compiled for the
// baseline instruction set.

/// [`BandedCholesky::factorize_panels`] as a `pulp` operation.
struct Factorize<'a>(&'a mut BandedCholesky);

impl pulp::WithSimd for Factorize<'_> {
    type Output = Result<(), usize>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        self.0.factorize_panels()
    }
}

/// The forward substitution L z = y (of a y zero before `forward_from`) and/or the
/// backward one Lᵀ x = z, in place, as a `pulp` operation: [`BandedCholesky::solve_in_place`],
/// [`forward_in_place`](BandedCholesky::forward_in_place) and
/// [`backward_in_place`](BandedCholesky::backward_in_place).
struct Substitution<'a> {
    f: &'a BandedCholesky,
    y: &'a mut [f64],
    forward_from: Option<usize>,
    backward: bool,
}

impl pulp::WithSimd for Substitution<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        if let Some(start) = self.forward_from {
            self.f.forward_impl(self.y, start);
        }
        if self.backward {
            self.f.backward_impl(self.y);
        }
    }
}

/// [`BandedCholesky::forward_columns`] as a `pulp` operation.
struct ForwardColumns<'a> {
    f: &'a BandedCholesky,
    z: &'a mut [f64],
    starts: &'a [usize],
}

impl pulp::WithSimd for ForwardColumns<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.f.forward_columns_impl(self.z, self.starts)
    }
}

/// Columns per panel of [`BandedCholesky::factorize`]: the trailing update reads and writes
/// each band entry once per panel.
pub const PANEL: usize = 4;

/// row[k] −= Σ_p ci[p]·cols[p][k], the terms subtracted one by one in the order p = 0, 1, …
/// (elementwise, so it vectorises over k without changing any rounding).
#[inline(always)]
fn rank_panel_update(row: &mut [f64], ci: &[f64; PANEL], cols: &[&[f64]; PANEL]) {
    let n = row.len();
    let cols: [&[f64]; PANEL] = std::array::from_fn(|p| &cols[p][..n]);
    for k in 0..n {
        let mut a = row[k];
        for p in 0..PANEL {
            a -= ci[p] * cols[p][k];
        }
        row[k] = a;
    }
}

/// Columns substituted together by [`BandedCholesky::forward_columns`].
pub const COLUMNS: usize = 4;

/// Rows per block of the trailing update in [`BandedCholesky::factorize`].
const ROWS: usize = 4;

/// The trailing update of ROWS consecutive band rows i0 + r (r < ROWS), i0 = j1 + `t0`:
/// row r holds column j1 + k at offset `off` − r + k (`off` = b − t0), and receives
/// a −= Σ_p ci[r][p]·cols[p][k] for k ≤ t0 + r, the terms subtracted one by one in the
/// order p = 0, 1, … as in [`rank_panel_update`].
#[inline(always)]
fn rank_panel_update_rows(
    rws: &mut [&mut [f64]; ROWS],
    t0: usize,
    off: usize,
    ci: &[[f64; PANEL]; ROWS],
    cols: &[&[f64]; PANEL],
) {
    // Columns 0 ..= t0 are held by every row of the block.
    let n = t0 + 1;
    let cs: [&[f64]; PANEL] = std::array::from_fn(|p| &cols[p][..n]);
    let [r0, r1, r2, r3] = rws;
    let (a0, a1, a2, a3) = (
        &mut r0[off..off + n],
        &mut r1[off - 1..off - 1 + n],
        &mut r2[off - 2..off - 2 + n],
        &mut r3[off - 3..off - 3 + n],
    );
    // Lanes of LANES columns, so that the loop vectorises over columns (not rows).
    const LANES: usize = 4;
    let full = n / LANES * LANES;
    let mut k = 0;
    while k < full {
        let x: [[f64; LANES]; PANEL] =
            std::array::from_fn(|p| std::array::from_fn(|e| cs[p][k + e]));
        for (r, a) in [&mut *a0, &mut *a1, &mut *a2, &mut *a3]
            .into_iter()
            .enumerate()
        {
            let mut v: [f64; LANES] = std::array::from_fn(|e| a[k + e]);
            for p in 0..PANEL {
                for e in 0..LANES {
                    v[e] -= ci[r][p] * x[p][e];
                }
            }
            a[k..k + LANES].copy_from_slice(&v);
        }
        k += LANES;
    }
    // The columns left over from whole lanes, one row at a time.
    let rest: [&[f64]; PANEL] = std::array::from_fn(|p| &cs[p][full..]);
    for (r, a) in [a0, a1, a2, a3].into_iter().enumerate() {
        rank_panel_update(&mut a[full..], &ci[r], &rest);
    }
    // The triangle beyond: row r also holds columns t0 + 1 ..= t0 + r.
    for r in 1..ROWS {
        let row = &mut rws[r][off - r + n..=off + t0];
        let beyond: [&[f64]; PANEL] = std::array::from_fn(|p| &cols[p][n..=t0 + r]);
        rank_panel_update(row, &ci[r], &beyond);
    }
}

/// Dot product with four independent partial sums, so the compiler can vectorise it
/// (a single running sum fixes the order of additions and forbids SIMD). The same sums in
/// the same order at every vector width.
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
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

    /// A symmetric positive definite band matrix of size n and half-bandwidth b with
    /// irregular entries (diagonally dominant).
    fn irregular(n: usize, b: usize) -> BandedCholesky {
        let mut f = BandedCholesky::zeros(n, b);
        for i in 0..n {
            for k in i.saturating_sub(b)..i {
                f.add(
                    i,
                    k,
                    ((i * 7 + k * 13) as f64 * 0.61).sin() / (1.0 + (i - k) as f64),
                );
            }
            f.add(i, i, 2.0 * b as f64 + 1.0 + (i as f64).cos());
        }
        f
    }

    /// The unblocked right-looking algorithm the panels must reproduce bit for bit.
    fn unblocked(mut f: BandedCholesky) -> Vec<f64> {
        let (n, b) = (f.n, f.b);
        for j in 0..n {
            let x = f.idx(j, j);
            f.l[x] = f.l[x].sqrt();
            let ljj = f.l[x];
            for i in j + 1..(j + b + 1).min(n) {
                let y = f.idx(i, j);
                f.l[y] /= ljj;
            }
            for k in j + 1..(j + b + 1).min(n) {
                for i in k..(j + b + 1).min(n) {
                    let d = f.l[f.idx(i, j)] * f.l[f.idx(k, j)];
                    let y = f.idx(i, k);
                    f.l[y] -= d;
                }
            }
        }
        f.l
    }

    /// The panel width and the SIMD width change no bit of the factor: compared with the
    /// unblocked algorithm, for sizes that are and are not multiples of the panel, with
    /// bandwidths below, at and above it.
    #[test]
    fn panels_reproduce_the_unblocked_factor_exactly() {
        for &(n, b) in &[
            (1, 0),
            (7, 3),
            (40, 5),
            (64, 8),
            (61, 9),
            (200, 37),
            (130, 129),
        ] {
            let reference = unblocked(irregular(n, b));
            let mut f = irregular(n, b);
            f.factorize().unwrap();
            assert_eq!(f.l, reference, "dispatched, n = {n}, b = {b}");
            let mut g = irregular(n, b);
            g.factorize_panels().unwrap();
            assert_eq!(g.l, reference, "scalar, n = {n}, b = {b}");
        }
    }

    /// The forward substitution from a later start gives the same z as from 0 up to
    /// rounding, and forward then backward solves the system.
    #[test]
    fn forward_from_a_start_and_backward_solve() {
        let (n, b) = (90, 11);
        let mut f = irregular(n, b);
        f.factorize().unwrap();
        let mut y: Vec<f64> = (0..n)
            .map(|i| if i < 30 { 0.0 } else { (i as f64).sin() })
            .collect();
        let mut z = y.clone();
        f.forward_in_place(&mut y, 0);
        f.forward_in_place(&mut z, 30);
        for i in 0..n {
            assert!((y[i] - z[i]).abs() <= 1e-14 * (1.0 + y[i].abs()), "{i}");
        }
        assert!(z[..30].iter().all(|v| *v == 0.0));
    }

    /// Several columns substituted together give each column's own substitution bit
    /// for bit, whatever their starts (equal, spread, beyond the band, a leftover group).
    #[test]
    fn forward_columns_reproduce_one_column_at_a_time() {
        for &(n, b, m) in &[
            (90usize, 11usize, 9usize),
            (200, 37, 4),
            (40, 5, 3),
            (61, 9, 13),
        ] {
            let mut f = irregular(n, b);
            f.factorize().unwrap();
            let starts: Vec<usize> = (0..m).map(|c| (c * 37 + (c * c) % 11) % n).collect();
            let mut z = vec![0.0; n * m];
            for c in 0..m {
                for i in starts[c]..n {
                    z[c * n + i] = ((i * 3 + c * 17) as f64 * 0.29).cos();
                }
            }
            let mut one = z.clone();
            for (c, col) in one.chunks_mut(n).enumerate() {
                f.forward_in_place(col, starts[c]);
            }
            f.forward_columns(&mut z, &starts);
            assert_eq!(z, one, "n = {n}, b = {b}, m = {m}");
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
