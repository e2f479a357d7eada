//! The frames a series writes (particles, walls, contacts) and their VTK layout.

use vtkio::model::{
    Attribute, Attributes, CellType, Cells, DataArray, ElementType, IOBuffer,
    UnstructuredGridPiece, VertexNumbers,
};

use crate::error::{Error, Result};

/// Material points of all bodies at one instant. Every vector has one entry per point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleFrame {
    /// Time of the frame (s).
    pub time: f64,
    /// Point positions (m).
    pub position: Vec<[f64; 2]>,
    /// Index of the body each point belongs to.
    pub body: Vec<u32>,
    /// Point velocity (m/s).
    pub velocity: Vec<[f64; 2]>,
    /// Displacement from the initial position (m).
    pub displacement: Vec<[f64; 2]>,
    /// Cauchy stress `[xx, yy, xy, zz]` (Pa); plane strain, so xz = yz = 0.
    pub stress: Vec<[f64; 4]>,
    /// Von Mises equivalent stress (Pa).
    pub von_mises: Vec<f64>,
    /// Equivalent plastic strain (–).
    pub plastic_strain: Vec<f64>,
    /// Point volume (m² per metre of thickness).
    pub volume: Vec<f64>,
}

/// Rigid walls at one instant: one line segment per wall.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WallFrame {
    /// Time of the frame (s).
    pub time: f64,
    /// Each wall's drawn extent, from one end to the other (m).
    pub segments: Vec<([f64; 2], [f64; 2])>,
    /// Reaction force on each wall (N per metre of thickness).
    pub force: Vec<[f64; 2]>,
    /// Wall id (as used in [`ContactFrame::bodies`]).
    pub id: Vec<u32>,
}

/// Active contacts at one instant. Every vector has one entry per contact.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ContactFrame {
    /// Time of the frame (s).
    pub time: f64,
    /// Contact point (m).
    pub position: Vec<[f64; 2]>,
    /// Unit normal, pointing from the first towards the second body.
    pub normal: Vec<[f64; 2]>,
    /// Normal force (N per metre of thickness, compression positive).
    pub normal_force: Vec<f64>,
    /// Tangential force along t = (−ny, nx) (N per metre of thickness).
    pub tangential_force: Vec<f64>,
    /// The two bodies in contact; a wall `w` is written `-1 - w`.
    pub bodies: Vec<[i64; 2]>,
}

/// Floating-point type of the points and float arrays of a `.vtu` (integer arrays such
/// as `body` keep their types).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    /// `Float32`: about 7 significant digits (relative rounding ≤ 6·10⁻⁸), half the
    /// bytes of `Float64`.
    #[default]
    Float32,
    /// `Float64`: the engine's values exactly.
    Float64,
}

impl crate::names::Named for Precision {
    const NAMES: &'static [(&'static str, Self)] = &[
        ("float32", Precision::Float32),
        ("float64", Precision::Float64),
    ];
}

impl Precision {
    /// `v` as a buffer of this precision (rounded to nearest for `Float32`).
    pub(super) fn buffer(self, v: Vec<f64>) -> IOBuffer {
        match self {
            Precision::Float64 => IOBuffer::new(v),
            Precision::Float32 => {
                IOBuffer::new(v.into_iter().map(|x| x as f32).collect::<Vec<f32>>())
            }
        }
    }
}

/// Something that can be written as one `.vtu` frame of a [`super::VtkSeries`].
pub trait Frame {
    /// Time of the frame (s), written into the `.pvd`.
    fn time(&self) -> f64;
    /// The frame as one unstructured grid piece (checked for consistent lengths), its
    /// points and float arrays in `precision`.
    fn to_piece(&self, precision: Precision) -> Result<UnstructuredGridPiece>;
}

pub(super) fn check_len(kind: &str, field: &str, len: usize, expected: usize) -> Result<()> {
    if len == expected {
        Ok(())
    } else {
        Err(Error::Format(format!(
            "{kind} frame: `{field}` has {len} entries, expected {expected} (one per {})",
            match kind {
                "wall" => "wall",
                "force-chain" => "pair",
                _ => "point",
            }
        )))
    }
}

pub(super) fn points_3d(p: impl Iterator<Item = [f64; 2]>, precision: Precision) -> IOBuffer {
    let mut v = Vec::new();
    for [x, y] in p {
        v.extend_from_slice(&[x, y, 0.0]);
    }
    precision.buffer(v)
}

fn vec3(v: &[[f64; 2]]) -> Vec<f64> {
    v.iter().flat_map(|&[x, y]| [x, y, 0.0]).collect()
}

fn array(name: &str, elem: ElementType, data: impl Into<IOBuffer>) -> Attribute {
    Attribute::DataArray(DataArray {
        name: name.to_string(),
        elem,
        data: data.into(),
    })
}

fn scalars(name: &str, data: impl Into<IOBuffer>) -> Attribute {
    array(
        name,
        ElementType::Scalars {
            num_comp: 1,
            lookup_table: None,
        },
        data,
    )
}

pub(super) fn generic(name: &str, num_comp: u32, data: impl Into<IOBuffer>) -> Attribute {
    array(name, ElementType::Generic(num_comp), data)
}

/// `n` cells of `verts_per_cell` consecutive points each.
pub(super) fn simple_cells(n: usize, verts_per_cell: usize, ty: CellType) -> Cells {
    let connectivity: Vec<u64> = (0..(n * verts_per_cell) as u64).collect();
    let offsets: Vec<u64> = (1..=n as u64).map(|i| i * verts_per_cell as u64).collect();
    Cells {
        cell_verts: VertexNumbers::XML {
            connectivity,
            offsets,
        },
        types: vec![ty; n],
    }
}

impl Frame for ParticleFrame {
    fn time(&self) -> f64 {
        self.time
    }

    fn to_piece(&self, precision: Precision) -> Result<UnstructuredGridPiece> {
        let n = self.position.len();
        let k = "particle";
        check_len(k, "body", self.body.len(), n)?;
        check_len(k, "velocity", self.velocity.len(), n)?;
        check_len(k, "displacement", self.displacement.len(), n)?;
        check_len(k, "stress", self.stress.len(), n)?;
        check_len(k, "von_mises", self.von_mises.len(), n)?;
        check_len(k, "plastic_strain", self.plastic_strain.len(), n)?;
        check_len(k, "volume", self.volume.len(), n)?;
        let stress: Vec<f64> = self
            .stress
            .iter()
            .flat_map(|&[xx, yy, xy, zz]| [xx, xy, 0.0, xy, yy, 0.0, 0.0, 0.0, zz])
            .collect();
        let f = |v: Vec<f64>| precision.buffer(v);
        let mut point = vec![
            generic("body", 1, self.body.clone()),
            array("velocity", ElementType::Vectors, f(vec3(&self.velocity))),
            generic("displacement", 3, f(vec3(&self.displacement))),
            array("stress", ElementType::Tensors, f(stress)),
            scalars("von_mises", f(self.von_mises.clone())),
        ];
        // Left out where no point has yielded (always for elastic bodies): read as zero.
        if self.plastic_strain.iter().any(|&e| e != 0.0) {
            point.push(generic("plastic_strain", 1, f(self.plastic_strain.clone())));
        }
        point.push(generic("volume", 1, f(self.volume.clone())));
        Ok(UnstructuredGridPiece {
            points: points_3d(self.position.iter().copied(), precision),
            cells: simple_cells(n, 1, CellType::Vertex),
            data: Attributes {
                point,
                cell: Vec::new(),
            },
        })
    }
}

impl Frame for WallFrame {
    fn time(&self) -> f64 {
        self.time
    }

    fn to_piece(&self, precision: Precision) -> Result<UnstructuredGridPiece> {
        let n = self.segments.len();
        check_len("wall", "force", self.force.len(), n)?;
        check_len("wall", "id", self.id.len(), n)?;
        let cell = vec![
            array(
                "force",
                ElementType::Vectors,
                precision.buffer(vec3(&self.force)),
            ),
            generic("id", 1, self.id.clone()),
        ];
        Ok(UnstructuredGridPiece {
            points: points_3d(self.segments.iter().flat_map(|&(a, b)| [a, b]), precision),
            cells: simple_cells(n, 2, CellType::Line),
            data: Attributes {
                point: Vec::new(),
                cell,
            },
        })
    }
}

impl Frame for ContactFrame {
    fn time(&self) -> f64 {
        self.time
    }

    fn to_piece(&self, precision: Precision) -> Result<UnstructuredGridPiece> {
        let n = self.position.len();
        let k = "contact";
        check_len(k, "normal", self.normal.len(), n)?;
        check_len(k, "normal_force", self.normal_force.len(), n)?;
        check_len(k, "tangential_force", self.tangential_force.len(), n)?;
        check_len(k, "bodies", self.bodies.len(), n)?;
        let force: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let [nx, ny] = self.normal[i];
                let (fn_, ft) = (self.normal_force[i], self.tangential_force[i]);
                [fn_ * nx - ft * ny, fn_ * ny + ft * nx]
            })
            .collect();
        let bodies: Vec<i64> = self.bodies.iter().flat_map(|b| *b).collect();
        let f = |v: Vec<f64>| precision.buffer(v);
        let point = vec![
            array("normal", ElementType::Normals, f(vec3(&self.normal))),
            scalars("normal_force", f(self.normal_force.clone())),
            generic("tangential_force", 1, f(self.tangential_force.clone())),
            array("force", ElementType::Vectors, f(vec3(&force))),
            generic("bodies", 2, bodies),
        ];
        Ok(UnstructuredGridPiece {
            points: points_3d(self.position.iter().copied(), precision),
            cells: simple_cells(n, 1, CellType::Vertex),
            data: Attributes {
                point,
                cell: Vec::new(),
            },
        })
    }
}
