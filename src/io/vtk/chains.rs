//! Force chains: one line per force-carrying pair (two bodies, or a body and a wall), the
//! way granular-physics users draw the contact network, with the pair's total contact
//! force as cell data.

use vtkio::model::{Attributes, CellType, UnstructuredGridPiece};

use super::frames::{check_len, generic, points_3d, simple_cells, Frame, Precision};
use crate::error::Result;

/// The force-carrying pairs at one instant. Every vector has one entry per pair.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ForceChainFrame {
    /// Time of the frame (s).
    pub time: f64,
    /// The line of a pair (m): from the centre of the first body to the centre of the
    /// second; for a wall, to the force-weighted mean point of the body's contacts on it.
    pub segments: Vec<[[f64; 2]; 2]>,
    /// The pair: body indices, a wall `w` written `-1 - w` (second entry).
    pub bodies: Vec<[i64; 2]>,
    /// Sum of the normal forces of the pair's contacts (N per metre of thickness,
    /// compression positive).
    pub normal_force: Vec<f64>,
    /// Magnitude of the pair's total contact force vector Σ(fn·n + ft·t) (N/m).
    pub force: Vec<f64>,
    /// Number of force-carrying contacts (markers) of the pair.
    pub contacts: Vec<u32>,
}

impl Frame for ForceChainFrame {
    fn time(&self) -> f64 {
        self.time
    }

    /// One `VTK_LINE` per pair (points 3D with z = 0); cell data `bodies` (2, Int64),
    /// `normal_force` (N/m), `force` (N/m) and `contacts` (UInt32).
    fn to_piece(&self, precision: Precision) -> Result<UnstructuredGridPiece> {
        let n = self.segments.len();
        let k = "force-chain";
        check_len(k, "bodies", self.bodies.len(), n)?;
        check_len(k, "normal_force", self.normal_force.len(), n)?;
        check_len(k, "force", self.force.len(), n)?;
        check_len(k, "contacts", self.contacts.len(), n)?;
        let bodies: Vec<i64> = self.bodies.iter().flatten().copied().collect();
        let cell = vec![
            generic("bodies", 2, bodies),
            generic(
                "normal_force",
                1,
                precision.buffer(self.normal_force.clone()),
            ),
            generic("force", 1, precision.buffer(self.force.clone())),
            generic("contacts", 1, self.contacts.clone()),
        ];
        Ok(UnstructuredGridPiece {
            points: points_3d(self.segments.iter().flat_map(|&[a, b]| [a, b]), precision),
            cells: simple_cells(n, 2, CellType::Line),
            data: Attributes {
                point: Vec::new(),
                cell,
            },
        })
    }
}
