//! VTK output: one XML UnstructuredGrid file (`.vtu`) per recorded step, collected by a
//! ParaView `.pvd` file that lists every frame with its time.
//!
//! Layout inside the output directory, for a series called `particles`:
//! ```text
//! particles.pvd
//! particles/step_000000.vtu
//! particles/step_000100.vtu
//! ```
//! Step numbers are zero-padded to six digits (more digits past 999 999).
//! Each `.vtu` is written atomically first and the `.pvd` is then rewritten atomically,
//! so at every moment the `.pvd` lists only complete frames: a run that fails keeps a
//! readable series.
//!
//! Encoding: vtkio's XML writer, binary arrays base64-encoded inline (`format="binary"`,
//! `header_type="UInt64"`), optionally zlib-compressed ([`VtkSeries::with_compression`]).
//! Points are 3D with z = 0; all floating point arrays are `Float64`.
//!
//! Arrays (names are a contract; see docs/design.md, "Output files"):
//!
//! | frame | cells | point data | cell data |
//! |---|---|---|---|
//! | [`ParticleFrame`] | `VTK_VERTEX` per point | `body` (UInt32), `velocity` (3, m/s), `displacement` (3, m), `stress` (9, Pa, full 3×3 row-major with σzz), `von_mises` (Pa), `plastic_strain` (–), `volume` (m² per m) | – |
//! | [`WallFrame`] | `VTK_LINE` per wall segment (2 points each) | – | `force` (3, N/m), `id` (UInt32) |
//! | [`ContactFrame`] | `VTK_VERTEX` per contact | `normal` (3), `normal_force` (N/m), `tangential_force` (N/m), `force` (3, N/m: fn·n + ft·t with t = (−ny, nx)), `bodies` (2, Int64; `-1 - wall_id` for walls) | – |

use std::fs;
use std::path::{Path, PathBuf};

use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataArray, DataSet, ElementType, IOBuffer,
    Piece, UnstructuredGridPiece, Version, VertexNumbers, Vtk,
};
use vtkio::xml::Compressor;

use super::atomic::{ensure_dir, write_atomic};
use super::fmt_f64;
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

/// Something that can be written as one `.vtu` frame of a [`VtkSeries`].
pub trait Frame {
    /// Time of the frame (s), written into the `.pvd`.
    fn time(&self) -> f64;
    /// The frame as one unstructured grid piece (checked for consistent lengths).
    fn to_piece(&self) -> Result<UnstructuredGridPiece>;
}

fn check_len(kind: &str, field: &str, len: usize, expected: usize) -> Result<()> {
    if len == expected {
        Ok(())
    } else {
        Err(Error::Format(format!(
            "{kind} frame: `{field}` has {len} entries, expected {expected} (one per {})",
            if kind == "wall" { "wall" } else { "point" }
        )))
    }
}

fn points_3d(p: impl Iterator<Item = [f64; 2]>) -> IOBuffer {
    let mut v = Vec::new();
    for [x, y] in p {
        v.extend_from_slice(&[x, y, 0.0]);
    }
    IOBuffer::new(v)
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

fn generic(name: &str, num_comp: u32, data: impl Into<IOBuffer>) -> Attribute {
    array(name, ElementType::Generic(num_comp), data)
}

/// `n` cells of `verts_per_cell` consecutive points each.
fn simple_cells(n: usize, verts_per_cell: usize, ty: CellType) -> Cells {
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

    fn to_piece(&self) -> Result<UnstructuredGridPiece> {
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
        let point = vec![
            generic("body", 1, self.body.clone()),
            array("velocity", ElementType::Vectors, vec3(&self.velocity)),
            generic("displacement", 3, vec3(&self.displacement)),
            array("stress", ElementType::Tensors, stress),
            scalars("von_mises", self.von_mises.clone()),
            generic("plastic_strain", 1, self.plastic_strain.clone()),
            generic("volume", 1, self.volume.clone()),
        ];
        Ok(UnstructuredGridPiece {
            points: points_3d(self.position.iter().copied()),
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

    fn to_piece(&self) -> Result<UnstructuredGridPiece> {
        let n = self.segments.len();
        check_len("wall", "force", self.force.len(), n)?;
        check_len("wall", "id", self.id.len(), n)?;
        let cell = vec![
            array("force", ElementType::Vectors, vec3(&self.force)),
            generic("id", 1, self.id.clone()),
        ];
        Ok(UnstructuredGridPiece {
            points: points_3d(self.segments.iter().flat_map(|&(a, b)| [a, b])),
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

    fn to_piece(&self) -> Result<UnstructuredGridPiece> {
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
        let point = vec![
            array("normal", ElementType::Normals, vec3(&self.normal)),
            scalars("normal_force", self.normal_force.clone()),
            generic("tangential_force", 1, self.tangential_force.clone()),
            array("force", ElementType::Vectors, vec3(&force)),
            generic("bodies", 2, bodies),
        ];
        Ok(UnstructuredGridPiece {
            points: points_3d(self.position.iter().copied()),
            cells: simple_cells(n, 1, CellType::Vertex),
            data: Attributes {
                point,
                cell: Vec::new(),
            },
        })
    }
}

fn vtk_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Format(format!("{}: VTK: {e}", path.display()))
}

/// Encodes a frame as the bytes of an XML `.vtu` file. `compression` is a zlib level
/// 1–9, or 0 for none.
pub fn encode_vtu<F: Frame + ?Sized>(frame: &F, compression: u32) -> Result<Vec<u8>> {
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        title: String::new(),
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(frame.to_piece()?),
        file_path: None,
    };
    let file = vtk
        .try_into_xml_format(Compressor::ZLib, compression)
        .map_err(|e| Error::Format(format!("VTK: {e}")))?;
    let mut buf = Vec::new();
    file.write(&mut buf)
        .map_err(|e| Error::Format(format!("VTK: {e}")))?;
    // vtkio omits `NumberOfPoints`/`NumberOfCells` when they are zero, which meshio
    // cannot read (KeyError); an empty frame (no contacts yet) is common, so put them in.
    const BARE: &[u8] = b"<Piece>";
    if let Some(i) = buf.windows(BARE.len()).position(|w| w == BARE) {
        buf.splice(
            i..i + BARE.len(),
            b"<Piece NumberOfPoints=\"0\" NumberOfCells=\"0\">"
                .iter()
                .copied(),
        );
    }
    Ok(buf)
}

/// Writes one frame to `path` as a standalone `.vtu` (atomically, uncompressed).
pub fn write_vtu<F: Frame + ?Sized>(path: impl AsRef<Path>, frame: &F) -> Result<()> {
    write_atomic(path, &encode_vtu(frame, 0)?)
}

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
    /// Reads a particle frame back from a `.vtu` written by [`VtkSeries`]; `time` is
    /// not stored in the `.vtu` (it lives in the `.pvd`) and is taken as given.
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
            plastic_strain: get("plastic_strain", 1)?.values.clone(),
            volume: get("volume", 1)?.values.clone(),
        })
    }
}

impl ParticleFrame {
    /// The expectation file read by `tests/python/check_vtu.py` for this frame (JSON:
    /// point count and the range of σyy).
    pub fn check_expectation_json(&self) -> String {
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
            "{{\"points\": {}, \"stress_yy_min\": {}, \"stress_yy_max\": {}}}\n",
            self.position.len(),
            num(lo),
            num(hi)
        )
    }
}

/// One frame listed in a `.pvd`.
#[derive(Clone, Debug, PartialEq)]
pub struct PvdEntry {
    /// Step number (from the file name `step_NNNNNN.vtu`).
    pub step: u64,
    /// Time (s).
    pub time: f64,
    /// File path relative to the `.pvd` (`NAME/step_NNNNNN.vtu`).
    pub file: String,
}

/// A time series of `.vtu` frames with its ParaView collection `NAME.pvd`.
#[derive(Clone, Debug)]
pub struct VtkSeries {
    dir: PathBuf,
    name: String,
    entries: Vec<PvdEntry>,
    compression: u32,
}

/// Series names become file names: keep them plain.
fn check_name(name: &str) -> Result<()> {
    let ok = !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.');
    if ok {
        Ok(())
    } else {
        Err(Error::BadParameter {
            name: "vtk series name".into(),
            message: format!(
                "`{name}` must be non-empty, not start with '.', and use only ASCII letters, digits, '_', '-', '.'"
            ),
        })
    }
}

impl VtkSeries {
    /// Starts a new series `NAME.pvd` + `NAME/` in `out_dir` (both created; an existing
    /// `NAME.pvd` is replaced at once by an empty collection, so stale frames of an
    /// earlier run are never listed).
    pub fn new(out_dir: impl AsRef<Path>, name: &str) -> Result<VtkSeries> {
        check_name(name)?;
        let dir = out_dir.as_ref().to_path_buf();
        ensure_dir(dir.join(name))?;
        let s = VtkSeries {
            dir,
            name: name.to_string(),
            entries: Vec::new(),
            compression: 0,
        };
        s.write_pvd()?;
        Ok(s)
    }

    /// Reopens an existing series for a restarted run: reads `NAME.pvd` back. Every
    /// listed file must exist. Use [`VtkSeries::truncate_after`] to drop frames past the
    /// restart step.
    pub fn resume(out_dir: impl AsRef<Path>, name: &str) -> Result<VtkSeries> {
        check_name(name)?;
        let dir = out_dir.as_ref().to_path_buf();
        let pvd = dir.join(format!("{name}.pvd"));
        let text = fs::read_to_string(&pvd).map_err(|e| Error::io(&pvd, e))?;
        let mut entries =
            parse_pvd(&text).map_err(|m| Error::Format(format!("{}: {m}", pvd.display())))?;
        for e in &entries {
            if !dir.join(&e.file).is_file() {
                return Err(Error::Format(format!(
                    "{}: listed frame `{}` does not exist",
                    pvd.display(),
                    e.file
                )));
            }
        }
        entries.sort_by_key(|e| e.step);
        ensure_dir(dir.join(name))?;
        Ok(VtkSeries {
            dir,
            name: name.to_string(),
            entries,
            compression: 0,
        })
    }

    /// zlib-compresses the arrays of later frames (`level` 1–9; 0 = none, the default).
    /// meshio, pyvista and ParaView all read compressed `.vtu`.
    pub fn with_compression(mut self, level: u32) -> Result<VtkSeries> {
        if level > 9 {
            return Err(Error::range(
                "vtk compression level",
                level,
                "allowed 0..=9",
            ));
        }
        self.compression = level;
        Ok(self)
    }

    /// Series name (`particles`, `walls`, `contacts`, ...).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Path of the `.pvd` file.
    pub fn pvd_path(&self) -> PathBuf {
        self.dir.join(format!("{}.pvd", self.name))
    }

    /// Path of the `.vtu` of `step` (whether written or not).
    pub fn frame_path(&self, step: u64) -> PathBuf {
        self.dir.join(Self::relative_file(&self.name, step))
    }

    fn relative_file(name: &str, step: u64) -> String {
        format!("{name}/step_{step:06}.vtu")
    }

    /// Frames written so far, by increasing step.
    pub fn entries(&self) -> &[PvdEntry] {
        &self.entries
    }

    /// Writes `frame` as the `.vtu` of `step`, then rewrites the `.pvd` listing it.
    /// Writing a step again replaces its frame. Returns the `.vtu` path.
    pub fn write<F: Frame + ?Sized>(&mut self, step: u64, frame: &F) -> Result<PathBuf> {
        let time = frame.time();
        if !time.is_finite() {
            return Err(Error::range("vtk frame time", time, "must be finite (s)"));
        }
        let path = self.frame_path(step);
        write_atomic(&path, &encode_vtu(frame, self.compression)?)?;
        let entry = PvdEntry {
            step,
            time,
            file: Self::relative_file(&self.name, step),
        };
        match self.entries.binary_search_by_key(&step, |e| e.step) {
            Ok(i) => self.entries[i] = entry,
            Err(i) => self.entries.insert(i, entry),
        }
        self.write_pvd()?;
        Ok(path)
    }

    /// Drops the frames after `step` (restart from a checkpoint): the `.pvd` is
    /// rewritten first, then their `.vtu` files are deleted.
    pub fn truncate_after(&mut self, step: u64) -> Result<()> {
        let keep = self.entries.partition_point(|e| e.step <= step);
        let dropped = self.entries.split_off(keep);
        self.write_pvd()?;
        for e in dropped {
            let p = self.dir.join(&e.file);
            match fs::remove_file(&p) {
                Ok(()) => {}
                Err(err) if err.kind() == std::io::ErrorKind::NotFound => {}
                Err(err) => return Err(Error::io(&p, err)),
            }
        }
        Ok(())
    }

    fn write_pvd(&self) -> Result<()> {
        write_atomic(self.pvd_path(), pvd_text(&self.entries).as_bytes())
    }
}

fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

fn xml_unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// The text of a `.pvd` collection listing `entries`.
pub fn pvd_text(entries: &[PvdEntry]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for e in entries {
        s.push_str(&format!(
            "    <DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
            fmt_f64(e.time),
            xml_escape(&e.file)
        ));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

/// Attributes `name="value"` (or single-quoted) of one tag body.
fn parse_attributes(tag: &str) -> std::result::Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    let mut rest = tag.trim_start();
    while !rest.is_empty() {
        let eq = rest
            .find('=')
            .ok_or_else(|| format!("malformed attributes in `{tag}`"))?;
        let key = rest[..eq].trim().to_string();
        let after = rest[eq + 1..].trim_start();
        let quote = after
            .chars()
            .next()
            .filter(|c| *c == '"' || *c == '\'')
            .ok_or_else(|| format!("unquoted attribute `{key}` in `{tag}`"))?;
        let end = after[1..]
            .find(quote)
            .ok_or_else(|| format!("unterminated attribute `{key}` in `{tag}`"))?;
        out.push((key, xml_unescape(&after[1..1 + end])));
        rest = after[end + 2..].trim_start();
    }
    Ok(out)
}

/// Step number from a file name `.../step_NNNNNN.vtu`.
fn step_of(file: &str) -> Option<u64> {
    let base = file.rsplit('/').next()?;
    base.strip_prefix("step_")?
        .strip_suffix(".vtu")?
        .parse()
        .ok()
}

/// Parses the `DataSet` entries of a `.pvd` written by [`pvd_text`] (tolerant of
/// whitespace, attribute order and quoting; not a general XML parser).
pub fn parse_pvd(text: &str) -> std::result::Result<Vec<PvdEntry>, String> {
    if !text.contains("type=\"Collection\"") && !text.contains("type='Collection'") {
        return Err("not a VTK Collection file".into());
    }
    let open = text.find("<Collection").ok_or("missing <Collection>")?;
    let close = text
        .find("</Collection>")
        .or_else(|| text[open..].find("/>").map(|i| open + i))
        .ok_or("missing </Collection>")?;
    let body = &text[open..close];
    let mut entries = Vec::new();
    let mut rest = body;
    while let Some(i) = rest.find("<DataSet") {
        let after = &rest[i + "<DataSet".len()..];
        let end = after.find('>').ok_or("unterminated <DataSet")?;
        let tag = after[..end].trim_end_matches('/');
        let attrs = parse_attributes(tag)?;
        let get = |k: &str| attrs.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str());
        let file = get("file").ok_or("<DataSet> without file")?.to_string();
        let ts = get("timestep").ok_or("<DataSet> without timestep")?;
        let time: f64 = ts
            .trim()
            .parse()
            .map_err(|_| format!("bad timestep `{ts}`"))?;
        let step = step_of(&file).ok_or_else(|| format!("file `{file}` is not NAME/step_N.vtu"))?;
        entries.push(PvdEntry { step, time, file });
        rest = &after[end..];
    }
    Ok(entries)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn particle_frame(n: usize, time: f64) -> ParticleFrame {
        let f = |i: usize, k: f64| (i as f64 + 1.0) * k;
        ParticleFrame {
            time,
            position: (0..n).map(|i| [f(i, 1e-3), f(i, -2e-3)]).collect(),
            body: (0..n).map(|i| (i % 3) as u32).collect(),
            velocity: (0..n).map(|i| [f(i, 0.1), f(i, -0.2)]).collect(),
            displacement: (0..n).map(|i| [f(i, 1e-6), f(i, 2e-6)]).collect(),
            stress: (0..n)
                .map(|i| {
                    [
                        f(i, 1.0e5),
                        f(i, -3.3e5) + 0.1234567891,
                        f(i, 7.0e3),
                        f(i, 1.1e5),
                    ]
                })
                .collect(),
            von_mises: (0..n).map(|i| f(i, 2.5e5)).collect(),
            plastic_strain: (0..n).map(|i| f(i, 1e-3)).collect(),
            volume: (0..n).map(|i| f(i, 1e-8)).collect(),
        }
    }

    #[test]
    fn particle_vtu_round_trip_through_vtkio() {
        let tmp = tempfile::tempdir().unwrap();
        let frame = particle_frame(5, 0.25);
        let mut s = VtkSeries::new(tmp.path(), "particles").unwrap();
        let path = s.write(7, &frame).unwrap();
        assert_eq!(path, tmp.path().join("particles/step_000007.vtu"));

        let d = read_vtu(&path).unwrap();
        assert_eq!(d.points.len(), 5);
        assert_eq!(d.points[2], [3e-3, -6e-3, 0.0]);
        assert_eq!(d.cell_types, vec![1u8; 5]);
        assert_eq!(d.offsets, vec![1, 2, 3, 4, 5]);
        let names: Vec<&str> = d.point_data.iter().map(|a| a.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "body",
                "velocity",
                "displacement",
                "stress",
                "von_mises",
                "plastic_strain",
                "volume"
            ]
        );
        let st = d.point_array("stress").unwrap();
        assert_eq!(st.num_comp, 9);
        let [xx, yy, xy, zz] = frame.stress[3];
        assert_eq!(st.tuple(3), &[xx, xy, 0.0, xy, yy, 0.0, 0.0, 0.0, zz]);
        assert_eq!(d.point_array("velocity").unwrap().num_comp, 3);
        assert_eq!(
            d.point_array("body").unwrap().values,
            vec![0.0, 1.0, 2.0, 0.0, 1.0]
        );

        // Typed read-back is exact (Float64 throughout).
        let back = ParticleFrame::read_vtu(&path, 0.25).unwrap();
        assert_eq!(back, frame);
    }

    #[test]
    fn compressed_frames_read_back_identically() {
        let tmp = tempfile::tempdir().unwrap();
        let frame = particle_frame(50, 1.0);
        let mut s = VtkSeries::new(tmp.path(), "particles")
            .unwrap()
            .with_compression(6)
            .unwrap();
        let path = s.write(0, &frame).unwrap();
        let text = fs::read_to_string(&path).unwrap();
        assert!(text.contains("vtkZLibDataCompressor"));
        assert_eq!(ParticleFrame::read_vtu(&path, 1.0).unwrap(), frame);
    }

    #[test]
    fn wall_and_contact_frames() {
        let tmp = tempfile::tempdir().unwrap();
        let walls = WallFrame {
            time: 0.0,
            segments: vec![([0.0, 0.0], [0.06, 0.0]), ([0.0, 0.06], [0.06, 0.06])],
            force: vec![[0.0, 12.5], [0.0, -12.5]],
            id: vec![0, 1],
        };
        let mut ws = VtkSeries::new(tmp.path(), "walls").unwrap();
        let d = read_vtu(ws.write(0, &walls).unwrap()).unwrap();
        assert_eq!(d.points.len(), 4);
        assert_eq!(d.cell_types, vec![3, 3]);
        assert_eq!(d.connectivity, vec![0, 1, 2, 3]);
        assert_eq!(d.offsets, vec![2, 4]);
        assert_eq!(d.cell_array("force").unwrap().tuple(1), &[0.0, -12.5, 0.0]);
        assert_eq!(d.cell_array("id").unwrap().values, vec![0.0, 1.0]);

        let contacts = ContactFrame {
            time: 0.0,
            position: vec![[0.01, 0.0]],
            normal: vec![[0.0, 1.0]],
            normal_force: vec![3.0],
            tangential_force: vec![0.5],
            bodies: vec![[-1, 4]],
        };
        let mut cs = VtkSeries::new(tmp.path(), "contacts").unwrap();
        let d = read_vtu(cs.write(0, &contacts).unwrap()).unwrap();
        assert_eq!(d.point_array("bodies").unwrap().values, vec![-1.0, 4.0]);
        assert_eq!(d.point_array("force").unwrap().values, vec![-0.5, 3.0, 0.0]);
    }

    #[test]
    fn empty_frame_is_written() {
        let tmp = tempfile::tempdir().unwrap();
        let mut s = VtkSeries::new(tmp.path(), "contacts").unwrap();
        let path = s.write(3, &ContactFrame::default()).unwrap();
        let d = read_vtu(&path).unwrap();
        assert!(d.points.is_empty());
        let text = fs::read_to_string(&path).unwrap();
        assert!(
            text.contains("<Piece NumberOfPoints=\"0\" NumberOfCells=\"0\">"),
            "{text}"
        );
    }

    #[test]
    fn mismatched_lengths_are_errors() {
        let mut f = particle_frame(3, 0.0);
        f.volume.pop();
        let err = encode_vtu(&f, 0).unwrap_err();
        assert!(
            err.to_string()
                .contains("`volume` has 2 entries, expected 3"),
            "{err}"
        );
    }

    #[test]
    fn pvd_is_valid_after_every_write_and_resumes() {
        let tmp = tempfile::tempdir().unwrap();
        let mut s = VtkSeries::new(tmp.path(), "particles").unwrap();
        let pvd = s.pvd_path();
        assert!(parse_pvd(&fs::read_to_string(&pvd).unwrap())
            .unwrap()
            .is_empty());
        let times = [0.0, 1.0e-4, 2.5e-4, 1.0e-12];
        for (k, &t) in times.iter().enumerate() {
            s.write(k as u64 * 100, &particle_frame(2, t)).unwrap();
            let listed = parse_pvd(&fs::read_to_string(&pvd).unwrap()).unwrap();
            assert_eq!(listed.len(), k + 1);
            for (j, e) in listed.iter().enumerate() {
                assert_eq!(e.step, j as u64 * 100);
                assert_eq!(e.time, times[j], "time must round-trip exactly");
                assert!(tmp.path().join(&e.file).is_file());
            }
        }
        // No temporary files anywhere.
        for d in [tmp.path().to_path_buf(), tmp.path().join("particles")] {
            for e in fs::read_dir(d).unwrap() {
                let n = e.unwrap().file_name().to_string_lossy().into_owned();
                assert!(!n.contains(super::super::atomic::TEMP_MARKER), "{n}");
            }
        }

        let mut r = VtkSeries::resume(tmp.path(), "particles").unwrap();
        assert_eq!(r.entries(), s.entries());
        r.truncate_after(150).unwrap();
        assert_eq!(r.entries().len(), 2);
        assert!(!tmp.path().join("particles/step_000200.vtu").exists());
        r.write(200, &particle_frame(2, 2.0e-4)).unwrap();
        let listed = parse_pvd(&fs::read_to_string(&pvd).unwrap()).unwrap();
        assert_eq!(
            listed.iter().map(|e| e.step).collect::<Vec<_>>(),
            [0, 100, 200]
        );

        // A fresh series replaces the old listing at once.
        let _fresh = VtkSeries::new(tmp.path(), "particles").unwrap();
        assert!(parse_pvd(&fs::read_to_string(&pvd).unwrap())
            .unwrap()
            .is_empty());
    }

    #[test]
    fn bad_names_and_times_are_errors() {
        let tmp = tempfile::tempdir().unwrap();
        assert!(VtkSeries::new(tmp.path(), "../x").is_err());
        assert!(VtkSeries::new(tmp.path(), "").is_err());
        let mut s = VtkSeries::new(tmp.path(), "p").unwrap();
        assert!(s.write(0, &particle_frame(1, f64::NAN)).is_err());
        assert!(VtkSeries::resume(tmp.path(), "missing").is_err());
    }

    /// Runs `tests/python/check_vtu.py` (meshio + pyvista) on a written series.
    /// Skipped, with a notice, when the Python modules are missing; the interpreter is
    /// `$MPMCD_PYTHON` or `python3`.
    #[test]
    fn python_readers_read_the_series() {
        let python = std::env::var("MPMCD_PYTHON").unwrap_or_else(|_| "python3".into());
        let probe = std::process::Command::new(&python)
            .args(["-c", "import meshio, pyvista"])
            .output();
        if !matches!(&probe, Ok(o) if o.status.success()) {
            eprintln!(
                "NOTICE: skipping python_readers_read_the_series: `{python} -c \"import meshio, pyvista\"` failed (set MPMCD_PYTHON to a venv with meshio and pyvista)"
            );
            return;
        }
        let tmp = tempfile::tempdir().unwrap();
        let mut s = VtkSeries::new(tmp.path(), "particles").unwrap();
        s.write(0, &ParticleFrame::default()).unwrap();
        let empty = tmp.path().join("particles/step_000000.vtu");
        let last = particle_frame(40, 1.5e-4);
        s.write(10, &last).unwrap();
        let expect = tmp.path().join("expect.json");
        fs::write(&expect, last.check_expectation_json()).unwrap();
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/check_vtu.py");
        let run = |exp: &Path| {
            std::process::Command::new(&python)
                .arg(&script)
                .arg(tmp.path())
                .arg(exp)
                .output()
                .unwrap()
        };
        let out = run(&expect);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "check_vtu.py failed:\n{stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains("points 40"), "{stdout}");

        // An empty frame (no points at all) is readable by both too.
        let out = std::process::Command::new(&python)
            .arg(&script)
            .arg(&empty)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && stdout.contains("points 0"),
            "empty frame:\n{stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );

        // A wrong expectation must fail.
        let wrong = tmp.path().join("wrong.csv");
        fs::write(&wrong, "points,stress_yy_min\n40,-1.0\n").unwrap();
        let out = run(&wrong);
        assert_eq!(
            out.status.code(),
            Some(1),
            "{}",
            String::from_utf8_lossy(&out.stdout)
        );
    }

    #[test]
    fn parse_pvd_tolerates_other_writers() {
        let text = "<?xml version='1.0'?>\n<VTKFile type='Collection' version='0.1'>\n<Collection>\n<DataSet part='0' file='p/step_000012.vtu' timestep='1.5e-3' />\n<DataSet timestep=\"2\" file=\"p/step_13.vtu\"></DataSet>\n</Collection></VTKFile>";
        let e = parse_pvd(text).unwrap();
        assert_eq!(e.len(), 2);
        assert_eq!((e[0].step, e[0].time), (12, 1.5e-3));
        assert_eq!((e[1].step, e[1].time), (13, 2.0));
        assert!(parse_pvd("<VTKFile type=\"UnstructuredGrid\"/>").is_err());
    }
}
