//! Uniform cell lists over a box: the neighbour search of a packing's contacts
//! (`Packing::contacts`) and of the relaxations' Verlet lists.

/// Uniform cell list over a box (any unit); points outside are clamped to edge cells.
pub(super) struct CellGrid {
    origin: [f64; 2],
    cell: [f64; 2],
    n: [usize; 2],
    head: Vec<usize>,
    next: Vec<usize>,
}

/// End of a cell's list.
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
