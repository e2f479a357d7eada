//! Reading `.vtu` frames back (restart checks, post-processing, tests), values as `f64`.

use crate::names::Named;
use std::fs;
use std::path::Path;

use vtkio::model::{Attribute, DataSet, IOBuffer, Piece, Vtk};

use super::frames::ParticleFrame;
use super::vtk_err;
use crate::error::{Error, Result};
use crate::io::fmt_f64;

/// One named data array read back from a `.vtu`, converted to `f64`.
#[derive(Clone, Debug, PartialEq)]
pub struct VtuArray {
    /// Array name.
    pub name: String,
    /// Components per tuple.
    pub num_comp: usize,
    /// `num_comp` values per point (or cell), interleaved.
    pub values: Vec<f64>,
}

impl VtuArray {
    /// The `i`-th tuple.
    pub fn tuple(&self, i: usize) -> &[f64] {
        &self.values[i * self.num_comp..(i + 1) * self.num_comp]
    }
    /// Number of tuples.
    pub fn len(&self) -> usize {
        self.values.len().checked_div(self.num_comp).unwrap_or(0)
    }
    /// Whether the array has no tuples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The contents of a single-piece UnstructuredGrid `.vtu`, as read back by vtkio
/// (for restart, post-processing and tests).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VtuData {
    /// Point coordinates (m).
    pub points: Vec<[f64; 3]>,
    /// VTK cell type codes (1 = vertex, 3 = line).
    pub cell_types: Vec<u8>,
    /// Cell connectivity (point indices of all cells, concatenated).
    pub connectivity: Vec<u64>,
    /// End offset of each cell in `connectivity`.
    pub offsets: Vec<u64>,
    /// Point data arrays in file order.
    pub point_data: Vec<VtuArray>,
    /// Cell data arrays in file order.
    pub cell_data: Vec<VtuArray>,
}

impl VtuData {
    /// The point data array called `name`.
    pub fn point_array(&self, name: &str) -> Option<&VtuArray> {
        self.point_data.iter().find(|a| a.name == name)
    }
    /// The cell data array called `name`.
    pub fn cell_array(&self, name: &str) -> Option<&VtuArray> {
        self.cell_data.iter().find(|a| a.name == name)
    }
}

fn to_f64(buf: &IOBuffer, path: &Path, what: &str) -> Result<Vec<f64>> {
    buf.cast_into::<f64>()
        .ok_or_else(|| vtk_err(path, format!("array `{what}` is not numeric")))
}

fn convert_attrs(attrs: &[Attribute], path: &Path) -> Result<Vec<VtuArray>> {
    let mut out = Vec::new();
    for a in attrs {
        if let Attribute::DataArray(d) = a {
            out.push(VtuArray {
                name: d.name.clone(),
                num_comp: d.num_comp(),
                values: to_f64(&d.data, path, &d.name)?,
            });
        }
    }
    Ok(out)
}

/// Reads a `.vtu` written by this module (any single-piece UnstructuredGrid).
pub fn read_vtu(path: impl AsRef<Path>) -> Result<VtuData> {
    let path = path.as_ref();
    let file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let vtk = Vtk::parse_xml(std::io::BufReader::new(file)).map_err(|e| vtk_err(path, e))?;
    let pieces = match vtk.data {
        DataSet::UnstructuredGrid { pieces, .. } => pieces,
        _ => return Err(vtk_err(path, "not an UnstructuredGrid")),
    };
    if pieces.len() != 1 {
        return Err(vtk_err(
            path,
            format!("expected one piece, found {}", pieces.len()),
        ));
    }
    let piece = match pieces.into_iter().next() {
        Some(Piece::Inline(p)) => *p,
        _ => return Err(vtk_err(path, "piece is not stored inline")),
    };
    let coords = to_f64(&piece.points, path, "Points")?;
    let points = coords.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let cell_types = piece.cells.types.iter().map(|t| *t as u8).collect();
    let (connectivity, offsets) = piece.cells.cell_verts.into_xml();
    Ok(VtuData {
        points,
        cell_types,
        connectivity,
        offsets,
        point_data: convert_attrs(&piece.data.point, path)?,
        cell_data: convert_attrs(&piece.data.cell, path)?,
    })
}

impl ParticleFrame {
    /// Reads a particle frame back from a `.vtu` written by [`super::VtkSeries`]; `time`
    /// is not stored in the `.vtu` (it lives in the `.pvd`) and is taken as given. A
    /// missing `plastic_strain` reads as zero; `Float32` values are widened exactly.
    pub fn read_vtu(path: impl AsRef<Path>, time: f64) -> Result<ParticleFrame> {
        let path = path.as_ref();
        let d = read_vtu(path)?;
        let n = d.points.len();
        let get = |name: &str, comps: usize| -> Result<&VtuArray> {
            let a = d
                .point_array(name)
                .ok_or_else(|| vtk_err(path, format!("missing point array `{name}`")))?;
            if a.num_comp != comps || a.values.len() != comps * n {
                return Err(vtk_err(
                    path,
                    format!(
                        "point array `{name}`: {} values of {} components, expected {n} of {comps}",
                        a.values.len(),
                        a.num_comp
                    ),
                ));
            }
            Ok(a)
        };
        let xy = |a: &VtuArray| -> Vec<[f64; 2]> {
            a.values.chunks_exact(3).map(|c| [c[0], c[1]]).collect()
        };
        Ok(ParticleFrame {
            time,
            position: d.points.iter().map(|p| [p[0], p[1]]).collect(),
            body: get("body", 1)?.values.iter().map(|&b| b as u32).collect(),
            velocity: xy(get("velocity", 3)?),
            displacement: xy(get("displacement", 3)?),
            stress: get("stress", 9)?
                .values
                .chunks_exact(9)
                .map(|s| [s[0], s[4], s[1], s[8]])
                .collect(),
            von_mises: get("von_mises", 1)?.values.clone(),
            // Left out of frames where it is zero at every point.
            plastic_strain: match d.point_array("plastic_strain") {
                Some(_) => get("plastic_strain", 1)?.values.clone(),
                None => vec![0.0; n],
            },
            volume: get("volume", 1)?.values.clone(),
        })
    }
}

impl ParticleFrame {
    /// The expectation file read by `tests/python/check_vtu.py` for this frame (JSON:
    /// point count and the range of σyy).
    /// `options` is how the file was written: its float type (`"float32"`/`"float64"`)
    /// and whether its arrays are zlib-compressed are checked too.
    pub fn check_expectation_json(&self, options: super::VtkOptions) -> String {
        let (lo, hi) = self
            .stress
            .iter()
            .map(|s| s[1])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        let num = |v: f64| {
            if v.is_finite() {
                fmt_f64(v)
            } else {
                "null".to_string()
            }
        };
        format!(
            "{{\"points\": {}, \"stress_yy_min\": {}, \"stress_yy_max\": {}, \"float_type\": \"{}\", \"compressed\": {}}}\n",
            self.position.len(),
            num(lo),
            num(hi),
            options.precision.name(),
            options.compression > 0
        )
    }
}
