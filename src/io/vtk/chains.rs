//! Force chains: one line per force-carrying pair (two bodies, or a body and a wall), the
//! way granular-physics users draw the contact network, with the pair's total contact
//! force as cell data.

use vtkio::model::{
    Attribute, Attributes, CellType, Cells, DataArray, ElementType, UnstructuredGridPiece,
    VertexNumbers,
};

use super::frames::{Frame, Precision};
use crate::error::{Error, Result};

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

fn cell_array(name: &str, num_comp: u32, data: vtkio::model::IOBuffer) -> Attribute {
    Attribute::DataArray(DataArray {
        name: name.to_string(),
        elem: ElementType::Generic(num_comp),
        data,
    })
}

impl Frame for ForceChainFrame {
    fn time(&self) -> f64 {
        self.time
    }

    /// One `VTK_LINE` per pair (points 3D with z = 0); cell data `bodies` (2, Int64),
    /// `normal_force` (N/m), `force` (N/m) and `contacts` (UInt32).
    fn to_piece(&self, precision: Precision) -> Result<UnstructuredGridPiece> {
        let n = self.segments.len();
        for (field, len) in [
            ("bodies", self.bodies.len()),
            ("normal_force", self.normal_force.len()),
            ("force", self.force.len()),
            ("contacts", self.contacts.len()),
        ] {
            if len != n {
                return Err(Error::Format(format!(
                    "force-chain frame: `{field}` has {len} entries, expected {n} (one per pair)"
                )));
            }
        }
        let xyz: Vec<f64> = self
            .segments
            .iter()
            .flat_map(|[a, b]| [a[0], a[1], 0.0, b[0], b[1], 0.0])
            .collect();
        let connectivity: Vec<u64> = (0..2 * n as u64).collect();
        let offsets: Vec<u64> = (1..=n as u64).map(|k| 2 * k).collect();
        let bodies: Vec<i64> = self.bodies.iter().flatten().copied().collect();
        let cell = vec![
            cell_array("bodies", 2, bodies.into()),
            cell_array(
                "normal_force",
                1,
                precision.buffer(self.normal_force.clone()),
            ),
            cell_array("force", 1, precision.buffer(self.force.clone())),
            cell_array("contacts", 1, self.contacts.clone().into()),
        ];
        Ok(UnstructuredGridPiece {
            points: precision.buffer(xyz),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity,
                    offsets,
                },
                types: vec![CellType::Line; n],
            },
            data: Attributes {
                point: Vec::new(),
                cell,
            },
        })
    }
}
