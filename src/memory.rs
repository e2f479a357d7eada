//! What a scene holds in memory, by part: [`Scene::memory_report`].
//!
//! The report sums the heap bytes (`Vec` capacity × element size) of the main structures:
//! the bodies' material points and boundary markers, each body's solver workspace
//! (stencils, nodal vectors, trial states and tangents, matrix pattern, banded factor or
//! sparse values and factor), the contacts, and what a step allocates and frees again:
//! the copy of the bodies kept for a retry, the nodal vectors of the Newton loop and the
//! Delassus blocks W_b. It reads the scene and changes nothing. It does not see the
//! allocator's own overhead and fragmentation, the thread stacks, the binary, the output
//! writers (VTK frames, checkpoints) or the history, so a process's resident set is
//! larger; compare with [`crate::io::run_info::peak_memory_bytes`].

use std::mem::size_of;

use crate::body::Body;
use crate::contact::{Contact, Partner};
use crate::math::Vec2;
use crate::Scene;

/// One part of a [`MemoryReport`].
#[derive(Clone, Debug, PartialEq)]
pub struct MemoryPart {
    /// What it is.
    pub name: String,
    /// Heap bytes (B).
    pub bytes: usize,
    /// Held only while a step runs (allocated and freed by the step), not between steps.
    pub during_step: bool,
}

/// Heap bytes of a scene by part, see the module docs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MemoryReport {
    /// Material points of all bodies.
    pub points: usize,
    /// Active grid nodes summed over the bodies (a node shared by two bodies counts twice).
    pub nodes: usize,
    /// Contacts of the last step.
    pub contacts: usize,
    /// Bodies whose iteration matrix is factorised sparse (the others are banded).
    pub sparse_bodies: usize,
    /// The parts, in the order of the module docs.
    pub parts: Vec<MemoryPart>,
}

fn vec_bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * size_of::<T>()
}

/// Heap bytes of a body's points (all their arrays) and of its boundary markers.
fn body_bytes(b: &Body) -> (usize, usize) {
    let p = &b.points;
    let points = vec_bytes(&p.position)
        + vec_bytes(&p.velocity)
        + vec_bytes(&p.displacement)
        + vec_bytes(&p.mass)
        + vec_bytes(&p.volume)
        + vec_bytes(&p.volume0)
        + vec_bytes(&p.deformation)
        + vec_bytes(&p.state);
    (points, vec_bytes(&b.surface))
}

/// The bytes a clone of the body allocates (a clone's capacity is its length).
fn body_clone_bytes(b: &Body) -> usize {
    let p = &b.points;
    let n = p.len();
    n * (3 * size_of::<Vec2>() + 3 * size_of::<f64>())
        + std::mem::size_of_val(p.state.as_slice())
        + std::mem::size_of_val(b.surface.as_slice())
}

/// Bytes of faer's sparse Cholesky factor of a pattern: values and index arrays of the
/// symbolic analysis (recomputed here, as the solver does it, since the solver's own
/// factor does not expose its size). `None` if the analysis fails.
fn sparse_factor_bytes(pattern: &faer::sparse::SymbolicSparseColMat<usize>) -> Option<usize> {
    use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymbolicCholeskyRaw};
    let sym = factorize_symbolic_cholesky(
        pattern.as_ref(),
        faer::Side::Lower,
        Default::default(),
        Default::default(),
    )
    .ok()?;
    let index = match sym.raw() {
        SymbolicCholeskyRaw::Simplicial(s) => s.col_ptr().len() + s.row_idx().len(),
        SymbolicCholeskyRaw::Supernodal(s) => {
            s.supernode_begin().len()
                + s.col_ptr_for_row_idx().len()
                + s.col_ptr_for_val().len()
                + s.row_idx().len()
        }
    };
    // Values, index arrays, and the fill-reducing permutation and its inverse.
    Some(
        sym.len_val() * size_of::<f64>()
            + index * size_of::<usize>()
            + 2 * sym.nrows() * size_of::<usize>(),
    )
}

/// Bytes of the Delassus operators that `contact::delassus::build` allocates for
/// contacts given as (body `b`, partner body `a` if not a wall): each body's W_b
/// (ncols² values, ncols = its contacts × `dims`), its block list, and each contact's
/// entries.
fn delassus_bytes(
    contacts: impl ExactSizeIterator<Item = (usize, Option<usize>)>,
    bodies: usize,
    dims: usize,
) -> usize {
    use crate::contact::delassus::Entry;
    let entries = contacts.len() * (size_of::<Vec<Entry>>() + 2 * size_of::<Entry>());
    let mut per_body = vec![0usize; bodies];
    for (b, a) in contacts {
        for body in std::iter::once(b).chain(a) {
            if let Some(n) = per_body.get_mut(body) {
                *n += 1;
            }
        }
    }
    let w: usize = per_body
        .iter()
        .map(|&n| (n * dims) * (n * dims) * size_of::<f64>() + n * size_of::<(usize, f64)>())
        .sum();
    w + entries
}

/// A contact as (body `b`, partner body `a` if not a wall).
fn contact_bodies(c: &Contact) -> (usize, Option<usize>) {
    match c.a {
        Partner::Body { body } => (c.b, Some(body)),
        _ => (c.b, None),
    }
}

impl Scene {
    /// Heap bytes of the scene by part (see the module docs); reads the scene only.
    /// The parts marked `during_step` are what the next step will allocate for the
    /// scene's current bodies and last contacts.
    pub fn memory_report(&self) -> MemoryReport {
        let mut parts: Vec<MemoryPart> = Vec::new();
        let mut add = |name: &str, bytes: usize, during_step: bool| match parts
            .iter_mut()
            .find(|p| p.name == name)
        {
            Some(p) => p.bytes += bytes,
            None => parts.push(MemoryPart {
                name: name.to_string(),
                bytes,
                during_step,
            }),
        };
        let (mut points_b, mut markers_b, mut clone_b) = (0, 0, 0);
        for b in &self.bodies {
            let (p, m) = body_bytes(b);
            points_b += p;
            markers_b += m;
            clone_b += body_clone_bytes(b);
        }
        add("points", points_b + vec_bytes(&self.bodies), false);
        add("boundary markers", markers_b, false);
        let mut nodes = 0;
        let mut sparse_bodies = 0;
        for s in &self.solvers {
            nodes += s.nodes.len();
            for (name, bytes) in s.heap_bytes() {
                add(name, bytes, false);
            }
        }
        let mut factor = 0;
        for pattern in self.solvers.iter().filter_map(|s| s.sparse_pattern()) {
            sparse_bodies += 1;
            factor += sparse_factor_bytes(pattern).unwrap_or(0);
        }
        add("sparse factor", factor, false);
        let warm = self.warm.capacity() * (size_of::<(i64, usize, usize)>() + 16 + 1);
        add("contacts", vec_bytes(&self.contacts) + warm, false);
        add("bodies' copy for a retry", clone_b, true);
        // v, v_free, H r (one Vec2 per node) and R (two f64 per node) of the Newton loop.
        add("step nodal vectors", nodes * 4 * size_of::<Vec2>(), true);
        let dims = if self.plan().friction { 2 } else { 1 };
        add(
            "Delassus blocks",
            delassus_bytes(
                self.contacts.iter().map(contact_bodies),
                self.bodies.len(),
                dims,
            ),
            true,
        );
        MemoryReport {
            points: self.bodies.iter().map(|b| b.points.len()).sum(),
            nodes,
            contacts: self.contacts.len(),
            sparse_bodies,
            parts,
        }
    }
}

impl MemoryReport {
    /// Total of all parts (B).
    pub fn total(&self) -> usize {
        self.parts.iter().map(|p| p.bytes).sum()
    }

    /// Total of the parts held between steps (B).
    pub fn held(&self) -> usize {
        self.parts
            .iter()
            .filter(|p| !p.during_step)
            .map(|p| p.bytes)
            .sum()
    }

    /// Bytes per material point of `bytes` (B); 0 without points.
    pub fn per_point(&self, bytes: usize) -> f64 {
        if self.points == 0 {
            0.0
        } else {
            bytes as f64 / self.points as f64
        }
    }

    /// A Markdown table: part, MB (10⁶ B), bytes per point, share of the total, and the
    /// totals held between steps and during a step.
    pub fn table(&self) -> String {
        let total = self.total().max(1) as f64;
        let mut s = String::from("| part | MB | B/point | share |\n|---|---|---|---|\n");
        for p in &self.parts {
            s += &format!(
                "| {}{} | {:.1} | {:.0} | {:.1}% |\n",
                p.name,
                if p.during_step {
                    " (during a step)"
                } else {
                    ""
                },
                p.bytes as f64 / 1e6,
                self.per_point(p.bytes),
                100.0 * p.bytes as f64 / total
            );
        }
        for (name, b) in [
            ("held between steps", self.held()),
            ("during a step, in all", self.total()),
        ] {
            s += &format!(
                "| **{name}** | {:.1} | {:.0} | {:.1}% |\n",
                b as f64 / 1e6,
                self.per_point(b),
                100.0 * b as f64 / total
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use crate::material::{LinearElastic, Material};
    use crate::math::Vec2;
    use crate::{Scene, SolverSettings};

    fn two_discs() -> Scene {
        let mut s = Scene::new(
            0.5e-3,
            SolverSettings {
                dt: 1e-5,
                ..Default::default()
            },
        )
        .unwrap();
        let m = s.add_material(Material::LinearElastic(
            LinearElastic::new(10e6, 0.45, 1000.0).unwrap(),
        ));
        s.add_disc(Vec2::new(0.0, 0.0), 2e-3, m, Vec2::new(1.0, 0.0))
            .unwrap();
        s.add_disc(Vec2::new(4.01e-3, 0.0), 2e-3, m, Vec2::zeros())
            .unwrap();
        s
    }

    #[test]
    fn report_counts_points_and_solver_workspaces() {
        let mut s = two_discs();
        let before = s.memory_report();
        let points: usize = s.bodies.iter().map(|b| b.points.len()).sum();
        assert_eq!(before.points, points);
        assert_eq!(before.nodes, 0, "no step, no active nodes");
        // The points' arrays are at least their lengths × sizes.
        let min_points =
            points * (3 * 16 + 3 * 8 + std::mem::size_of::<crate::material::MaterialState>());
        let part = |r: &super::MemoryReport, n: &str| {
            r.parts
                .iter()
                .find(|p| p.name == n)
                .map(|p| p.bytes)
                .unwrap()
        };
        assert!(part(&before, "points") >= min_points);
        for _ in 0..3 {
            s.step().unwrap();
        }
        let after = s.memory_report();
        assert!(after.nodes > 0);
        assert!(part(&after, "stencils") >= points * std::mem::size_of::<crate::shape::Stencil>());
        assert!(part(&after, "banded factor") + part(&after, "sparse values") > 0);
        assert!(after.held() > before.held());
        assert!(after.total() >= after.held());
        assert_eq!(
            after.total(),
            after.parts.iter().map(|p| p.bytes).sum::<usize>()
        );
        // The report is read-only: the same scene gives the same report.
        assert_eq!(s.memory_report(), after);
        let table = after.table();
        assert!(table.contains("| stencils |"), "{table}");
        assert!(table.contains("held between steps"), "{table}");
    }

    #[test]
    fn delassus_blocks_grow_with_the_square_of_a_body_s_contacts() {
        use super::delassus_bytes;
        use crate::contact::delassus::Entry;
        use std::mem::size_of;
        let entry = size_of::<Vec<Entry>>() + 2 * size_of::<Entry>();
        let list = size_of::<(usize, f64)>();
        let pair = (1usize, Some(0usize));
        // One body–body contact: each body's W is 1×1.
        assert_eq!(
            delassus_bytes([pair].into_iter(), 2, 1),
            2 * (8 + list) + entry
        );
        // Three, with friction: each body's W is 6×6.
        assert_eq!(
            delassus_bytes([pair; 3].into_iter(), 2, 2),
            2 * (36 * 8 + 3 * list) + 3 * entry
        );
        // Wall contacts enter one body; an index out of range is skipped, not a panic.
        assert_eq!(
            delassus_bytes([(0, None), (0, None), (7, None)].into_iter(), 2, 1),
            4 * 8 + 2 * list + 3 * entry
        );
        assert_eq!(delassus_bytes(std::iter::empty(), 2, 1), 0);
    }
}
