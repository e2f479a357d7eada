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
//! Encoding ([`VtkOptions`]): vtkio's XML writer, binary arrays base64-encoded inline
//! (`format="binary"`, `header_type="UInt64"`), zlib-compressed (level 6 by default;
//! `vtkZLibDataCompressor`, read by meshio, pyvista/VTK and ParaView). Points are 3D with
//! z = 0; points and float arrays are `Float32` by default ([`Precision`]), `Float64` on
//! request. `Float32` rounds a coordinate of 0.06 m by at most 3.7·10⁻⁹ m (half an ulp),
//! far below a cell; small motions are read from `displacement`, which keeps 7
//! significant digits of its own size.
//!
//! Arrays (names are a contract; see docs/design.md, "Output files"):
//!
//! | frame | cells | point data | cell data |
//! |---|---|---|---|
//! | [`ParticleFrame`] | `VTK_VERTEX` per point | `body` (UInt32), `velocity` (3, m/s), `displacement` (3, m), `stress` (9, Pa, Cauchy, tension positive, full 3×3 row-major with σzz), `von_mises` (Pa), `plastic_strain` (–, left out of a frame where it is zero at every point), `volume` (m² per m) | – |
//! | [`WallFrame`] | `VTK_LINE` per wall segment (2 points each) | – | `force` (3, N/m), `id` (UInt32) |
//! | [`OutlineFrame`] | `VTK_POLYGON` per body (its boundary polyline) | – | `body` (UInt32), `mean_stress` (9, Pa, volume average, tension positive), `mean_von_mises` (Pa, volume average) |
//! | [`ForceChainFrame`] | `VTK_LINE` per force-carrying pair (body centre to body centre; to the mean contact point on a wall) | – | `bodies` (2, Int64; `-1 - wall_id` for walls), `normal_force` (N/m, sum over the pair's contacts), `force` (N/m, magnitude of the pair's total force), `contacts` (UInt32) |
//! | [`ContactFrame`] | `VTK_VERTEX` per contact | `normal` (3), `normal_force` (N/m), `tangential_force` (N/m), `force` (3, N/m: fn·n + ft·t with t = (−ny, nx)), `bodies` (2, Int64; `-1 - wall_id` for walls) | – |

mod chains;
mod frames;
mod outline;
mod pvd;
mod read;
#[cfg(test)]
mod tests;

use std::fs;
use std::path::{Path, PathBuf};

use vtkio::model::{ByteOrder, DataSet, Version, Vtk};
use vtkio::xml::Compressor;

use super::atomic::{ensure_dir, write_atomic};
use crate::error::{Error, Result};

pub use chains::ForceChainFrame;
pub use frames::{ContactFrame, Frame, ParticleFrame, Precision, WallFrame};
pub use outline::OutlineFrame;
pub use pvd::{parse_pvd, pvd_text, PvdEntry};
pub use read::{read_vtu, VtuArray, VtuData};

fn vtk_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Format(format!("{}: VTK: {e}", path.display()))
}

/// How the frames of a series are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VtkOptions {
    /// zlib level 1–9, or 0 for uncompressed arrays.
    pub compression: u32,
    /// Floating-point type of points and float arrays.
    pub precision: Precision,
}

impl Default for VtkOptions {
    /// zlib level 6 (zlib's own default: within a few per cent of level 9's size at a
    /// fraction of its time), `Float32`.
    fn default() -> Self {
        VtkOptions {
            compression: 6,
            precision: Precision::Float32,
        }
    }
}

impl VtkOptions {
    /// Uncompressed `Float64`: the engine's values exactly, the largest files.
    pub const EXACT: VtkOptions = VtkOptions {
        compression: 0,
        precision: Precision::Float64,
    };
}

/// Encodes a frame as the bytes of an XML `.vtu` file.
pub fn encode_vtu<F: Frame + ?Sized>(frame: &F, options: VtkOptions) -> Result<Vec<u8>> {
    if options.compression > 9 {
        return Err(Error::range(
            "vtk compression level",
            options.compression,
            "allowed 0..=9",
        ));
    }
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        title: String::new(),
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(frame.to_piece(options.precision)?),
        file_path: None,
    };
    let file = vtk
        .try_into_xml_format(Compressor::ZLib, options.compression)
        .map_err(|e| Error::Format(format!("VTK: {e}")))?;
    let mut buf = Vec::new();
    file.write(&mut buf)
        .map_err(|e| Error::Format(format!("VTK: {e}")))?;
    // vtkio writes cell connectivity and offsets as UInt64; meshio 5.3 cannot read
    // polygon cells with unsigned offsets (numpy turns uint64 − int64 into float64), so
    // declare them Int64: the same bytes for every index below 2⁶³.
    for name in ["connectivity", "offsets"] {
        let from = format!("type=\"UInt64\" Name=\"{name}\"");
        let to = format!("type=\"Int64\" Name=\"{name}\"");
        if let Some(i) = find(&buf, from.as_bytes()) {
            buf.splice(i..i + from.len(), to.bytes());
        }
    }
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

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

/// Writes one frame to `path` as a standalone `.vtu` (atomically).
pub fn write_vtu<F: Frame + ?Sized>(
    path: impl AsRef<Path>,
    frame: &F,
    options: VtkOptions,
) -> Result<()> {
    write_atomic(path, &encode_vtu(frame, options)?)
}

/// A time series of `.vtu` frames with its ParaView collection `NAME.pvd`.
#[derive(Clone, Debug)]
pub struct VtkSeries {
    dir: PathBuf,
    name: String,
    entries: Vec<PvdEntry>,
    options: VtkOptions,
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
            options: VtkOptions::default(),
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
            options: VtkOptions::default(),
        })
    }

    /// The encoding of later frames (default [`VtkOptions::default`]: zlib, `Float32`).
    pub fn with_options(mut self, options: VtkOptions) -> Result<VtkSeries> {
        self.set_options(options)?;
        Ok(self)
    }

    /// Changes the encoding of later frames; a zlib level above 9 is an error.
    pub fn set_options(&mut self, options: VtkOptions) -> Result<()> {
        if options.compression > 9 {
            return Err(Error::range(
                "vtk compression level",
                options.compression,
                "allowed 0..=9",
            ));
        }
        self.options = options;
        Ok(())
    }

    /// zlib level of later frames (`level` 1–9; 0 = none). meshio, pyvista and ParaView
    /// all read compressed `.vtu`.
    pub fn with_compression(self, level: u32) -> Result<VtkSeries> {
        let precision = self.options.precision;
        self.with_options(VtkOptions {
            compression: level,
            precision,
        })
    }

    /// The encoding of later frames.
    pub fn options(&self) -> VtkOptions {
        self.options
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
        write_atomic(&path, &encode_vtu(frame, self.options)?)?;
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
