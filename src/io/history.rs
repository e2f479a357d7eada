//! `history.csv`: one row per recorded step.
//!
//! Columns: always [`BASE_COLUMNS`]
//! (`step,time,dt,retries,newton_iters,contact_iters,wall_s`),
//! then the script's own columns (SI units) in the order of the first row.
//!
//! Column rules (deterministic, whatever the flush timing):
//! - The **first row pushed fixes the header** (or [`History::with_columns`] fixes it
//!   up front; a loaded file keeps its header).
//! - A later row may **omit** a column: the cell is written empty.
//! - A later row with a **new** column name is rejected with
//!   [`Error::BadParameter`] naming the column and listing the known ones; nothing of
//!   that row is recorded. Record every quantity (NaN if need be) in the first row, or
//!   declare the columns with [`History::with_columns`].
//! - Names must be non-empty, must not repeat a base column or appear twice in a row,
//!   and must not contain `,` `"` or line breaks.
//!
//! Numbers are written so that they parse back to the same `f64` (see
//! [`fmt_f64`]); non-finite values are written `NaN`, `inf`, `-inf`.
//! [`History::flush`] rewrites the whole file atomically; call it about once a second
//! and at the end of the run. Rows are encoded once, when pushed, so a flush costs one
//! file write of the current size.

use std::path::{Path, PathBuf};

use super::atomic::write_atomic;
use super::fmt_f64;
use crate::error::{Error, Result};

/// The leading columns of every `history.csv`.
pub const BASE_COLUMNS: [&str; 7] = [
    "step",
    "time",
    "dt",
    "retries",
    "newton_iters",
    "contact_iters",
    "wall_s",
];

/// One recorded step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Row {
    /// Step number.
    pub step: u64,
    /// Time at the end of the step (s).
    pub time: f64,
    /// Step size (s): that of the step that ended at `time`, after any retries.
    pub dt: f64,
    /// Attempts of that step that failed and were retried with dt/2 (adaptive stepping).
    pub retries: usize,
    /// Newton iterations of the step.
    pub newton_iters: usize,
    /// Contact solver iterations of the step (all Newton iterations together).
    pub contact_iters: usize,
    /// Wall-clock time since the start of the run (s).
    pub wall_s: f64,
    /// The script's quantities, `(column, value)`, SI units.
    pub values: Vec<(String, f64)>,
}

impl Row {
    /// A row with the given step, time and step size; the other base values are zero.
    pub fn new(step: u64, time: f64, dt: f64) -> Row {
        Row {
            step,
            time,
            dt,
            ..Row::default()
        }
    }

    /// Adds a user value (builder style).
    pub fn with(mut self, name: impl Into<String>, value: f64) -> Row {
        self.values.push((name.into(), value));
        self
    }

    /// Value of column `name` (base or user), if the row has it.
    pub fn get(&self, name: &str) -> Option<f64> {
        match name {
            "step" => Some(self.step as f64),
            "time" => Some(self.time),
            "dt" => Some(self.dt),
            "retries" => Some(self.retries as f64),
            "newton_iters" => Some(self.newton_iters as f64),
            "contact_iters" => Some(self.contact_iters as f64),
            "wall_s" => Some(self.wall_s),
            _ => self.values.iter().find(|(n, _)| n == name).map(|(_, v)| *v),
        }
    }
}

/// The rows of `history.csv`, kept in memory and written whole by [`History::flush`].
#[derive(Clone, Debug)]
pub struct History {
    path: PathBuf,
    columns: Vec<String>,
    fixed: bool,
    rows: Vec<Row>,
    /// The encoded rows (everything after the header line).
    body: String,
    /// Rows pushed (or file never written) since the last flush.
    dirty: bool,
}

fn bad_column(name: &str, message: String) -> Error {
    Error::BadParameter {
        name: format!("history column `{name}`"),
        message,
    }
}

fn check_column_name(name: &str) -> Result<()> {
    if name.is_empty() {
        return Err(bad_column(name, "column names must not be empty".into()));
    }
    if name.contains([',', '"', '\n', '\r']) {
        return Err(bad_column(
            name,
            "column names must not contain ',', '\"' or line breaks".into(),
        ));
    }
    if BASE_COLUMNS.contains(&name) {
        return Err(bad_column(
            name,
            format!(
                "is a base column, always written; base columns: {}",
                BASE_COLUMNS.join(",")
            ),
        ));
    }
    Ok(())
}

impl History {
    /// An empty history that will be written to `path`; the first pushed row fixes the
    /// header. Nothing is written before [`History::flush`].
    pub fn new(path: impl AsRef<Path>) -> History {
        History {
            path: path.as_ref().to_path_buf(),
            columns: Vec::new(),
            fixed: false,
            rows: Vec::new(),
            body: String::new(),
            dirty: true,
        }
    }

    /// An empty history whose user columns are fixed now, in this order.
    pub fn with_columns<S: AsRef<str>>(path: impl AsRef<Path>, columns: &[S]) -> Result<History> {
        let mut h = History::new(path);
        for c in columns {
            let c = c.as_ref();
            check_column_name(c)?;
            if h.columns.iter().any(|k| k == c) {
                return Err(bad_column(c, "is declared twice".into()));
            }
            h.columns.push(c.to_string());
        }
        h.fixed = true;
        Ok(h)
    }

    /// Reads an existing `history.csv` (restart, tests, post-processing). Its header is
    /// kept; later pushes follow the column rules above.
    pub fn load(path: impl AsRef<Path>) -> Result<History> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let fail =
            |line: usize, msg: String| Error::Format(format!("{}:{line}: {msg}", path.display()));
        let mut lines = text.lines().enumerate();
        let header = lines
            .next()
            .map(|(_, l)| l)
            .ok_or_else(|| fail(1, "empty file, expected a header".into()))?;
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        if names.len() < BASE_COLUMNS.len() || names[..BASE_COLUMNS.len()] != BASE_COLUMNS {
            return Err(fail(
                1,
                format!("header must start with {}", BASE_COLUMNS.join(",")),
            ));
        }
        let mut h = History::with_columns(path, &names[BASE_COLUMNS.len()..])
            .map_err(|e| fail(1, e.to_string()))?;
        // A header without user columns fixes nothing until a row is seen.
        h.fixed = names.len() > BASE_COLUMNS.len();
        for (i, line) in lines {
            let lineno = i + 1;
            if line.trim().is_empty() {
                continue;
            }
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if cells.len() != names.len() {
                return Err(fail(
                    lineno,
                    format!(
                        "{} cells, expected {} (the header's)",
                        cells.len(),
                        names.len()
                    ),
                ));
            }
            let float = |k: usize| -> Result<f64> {
                cells[k]
                    .parse::<f64>()
                    .map_err(|_| fail(lineno, format!("`{}`: bad number `{}`", names[k], cells[k])))
            };
            let int = |k: usize| -> Result<u64> {
                cells[k].parse::<u64>().map_err(|_| {
                    fail(
                        lineno,
                        format!("`{}`: bad integer `{}`", names[k], cells[k]),
                    )
                })
            };
            let mut row = Row {
                step: int(0)?,
                time: float(1)?,
                dt: float(2)?,
                retries: int(3)? as usize,
                newton_iters: int(4)? as usize,
                contact_iters: int(5)? as usize,
                wall_s: float(6)?,
                values: Vec::new(),
            };
            for k in BASE_COLUMNS.len()..names.len() {
                if !cells[k].is_empty() {
                    row.values.push((names[k].to_string(), float(k)?));
                }
            }
            h.push(row)?;
        }
        h.dirty = false;
        Ok(h)
    }

    /// Records a row (see the column rules in the module docs). On error nothing is
    /// recorded.
    pub fn push(&mut self, row: Row) -> Result<()> {
        let mut new_columns: Vec<String> = Vec::new();
        for (i, (name, _)) in row.values.iter().enumerate() {
            check_column_name(name)?;
            if row.values[..i].iter().any(|(n, _)| n == name) {
                return Err(bad_column(name, "appears twice in one row".into()));
            }
            if !self.columns.iter().any(|c| c == name) {
                if self.fixed {
                    let mut known: Vec<&str> = BASE_COLUMNS.to_vec();
                    known.extend(self.columns.iter().map(String::as_str));
                    return Err(bad_column(
                        name,
                        format!(
                            "is not in the header of {}, which was fixed by the first row; known columns: {}. Record every column in the first row (a missing value is written empty)",
                            self.path.display(),
                            known.join(",")
                        ),
                    ));
                }
                new_columns.push(name.clone());
            }
        }
        self.columns.extend(new_columns);
        self.fixed = true;
        // Normalise to header order, omitting missing values.
        let values: Vec<(String, f64)> = self
            .columns
            .iter()
            .filter_map(|c| {
                row.values
                    .iter()
                    .find(|(n, _)| n == c)
                    .map(|(_, v)| (c.clone(), *v))
            })
            .collect();
        let row = Row { values, ..row };
        self.encode_row(&row);
        self.rows.push(row);
        self.dirty = true;
        Ok(())
    }

    fn encode_row(&mut self, row: &Row) {
        use std::fmt::Write;
        let _ = write!(
            self.body,
            "{},{},{},{},{},{},{}",
            row.step,
            fmt_f64(row.time),
            fmt_f64(row.dt),
            row.retries,
            row.newton_iters,
            row.contact_iters,
            fmt_f64(row.wall_s)
        );
        let mut vals = row.values.iter().peekable();
        for c in &self.columns {
            self.body.push(',');
            if let Some((_, v)) = vals.next_if(|(n, _)| n == c) {
                self.body.push_str(&fmt_f64(*v));
            }
        }
        self.body.push('\n');
    }

    fn header(&self) -> String {
        let mut h = BASE_COLUMNS.join(",");
        for c in &self.columns {
            h.push(',');
            h.push_str(c);
        }
        h.push('\n');
        h
    }

    /// Rewrites the file atomically if anything changed since the last flush (the
    /// first flush always writes, so an empty run still leaves a header).
    pub fn flush(&mut self) -> Result<()> {
        if !self.dirty {
            return Ok(());
        }
        let mut text = self.header();
        text.push_str(&self.body);
        write_atomic(&self.path, text.as_bytes())?;
        self.dirty = false;
        Ok(())
    }

    /// Drops rows with `step > step` (restart from a checkpoint). Call
    /// [`History::flush`] to write the result.
    pub fn truncate_after(&mut self, step: u64) {
        let before = self.rows.len();
        self.rows.retain(|r| r.step <= step);
        if self.rows.len() != before {
            self.body.clear();
            let rows = std::mem::take(&mut self.rows);
            for r in &rows {
                self.encode_row(r);
            }
            self.rows = rows;
            self.dirty = true;
        }
    }

    /// Path of the CSV file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The full header: base columns, then user columns.
    pub fn columns(&self) -> Vec<&str> {
        let mut c: Vec<&str> = BASE_COLUMNS.to_vec();
        c.extend(self.columns.iter().map(String::as_str));
        c
    }

    /// The user columns, in header order.
    pub fn user_columns(&self) -> &[String] {
        &self.columns
    }

    /// Whether the header is fixed (a row was pushed, columns were declared, or the
    /// history was loaded with user columns or rows).
    pub fn is_fixed(&self) -> bool {
        self.fixed
    }

    /// The recorded rows; each row's values are in header order, missing ones omitted.
    pub fn rows(&self) -> &[Row] {
        &self.rows
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether no row was recorded.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// One column (base or user) over all rows, `None` where a row lacks it; `None`
    /// altogether for an unknown column.
    pub fn column(&self, name: &str) -> Option<Vec<Option<f64>>> {
        if !BASE_COLUMNS.contains(&name) && !self.columns.iter().any(|c| c == name) {
            return None;
        }
        Some(self.rows.iter().map(|r| r.get(name)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: u64) -> Row {
        Row {
            step,
            time: step as f64 * 1.0e-5,
            dt: 1.0e-5,
            retries: 0,
            newton_iters: 3,
            contact_iters: 17,
            wall_s: 0.1 + step as f64 * 0.01,
            values: Vec::new(),
        }
    }

    #[test]
    fn header_and_round_trip() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("history.csv");
        let mut h = History::new(&path);
        h.push(
            row(0)
                .with("stress_yy", 0.1 + 0.2)
                .with("strain_yy", -1.0e-7),
        )
        .unwrap();
        // Missing column: written empty.
        h.push(row(10).with("strain_yy", 2.5e-3)).unwrap();
        // Order inside a row does not matter.
        h.push(row(20).with("strain_yy", f64::NAN).with("stress_yy", 4.0e5))
            .unwrap();
        h.flush().unwrap();

        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "step,time,dt,retries,newton_iters,contact_iters,wall_s,stress_yy,strain_yy"
        );
        assert_eq!(lines[1], "0,0,1e-5,0,3,17,0.1,0.30000000000000004,-1e-7");
        assert!(lines[2].ends_with(",,0.0025"), "{}", lines[2]);
        assert!(lines[3].ends_with(",400000,NaN"), "{}", lines[3]);

        let back = History::load(&path).unwrap();
        assert_eq!(back.columns(), h.columns());
        assert_eq!(back.len(), 3);
        for (a, b) in back.rows().iter().zip(h.rows()) {
            assert_eq!(a.step, b.step);
            assert_eq!(a.time.to_bits(), b.time.to_bits());
            assert_eq!(a.wall_s.to_bits(), b.wall_s.to_bits());
            assert_eq!(a.values.len(), b.values.len());
            for ((na, va), (nb, vb)) in a.values.iter().zip(&b.values) {
                assert_eq!(na, nb);
                assert_eq!(va.to_bits(), vb.to_bits());
            }
        }
        assert_eq!(
            back.column("stress_yy").unwrap(),
            vec![Some(0.30000000000000004), None, Some(4.0e5)]
        );
        assert_eq!(back.column("newton_iters").unwrap(), vec![Some(3.0); 3]);
        assert!(back.column("nope").is_none());
    }

    #[test]
    fn new_column_after_first_row_is_an_error_listing_known_columns() {
        let tmp = tempfile::tempdir().unwrap();
        let mut h = History::new(tmp.path().join("history.csv"));
        h.push(row(0).with("stress", 1.0)).unwrap();
        let err = h
            .push(row(1).with("stress", 2.0).with("coordination", 4.0))
            .unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("`coordination`"), "{msg}");
        assert!(
            msg.contains("step,time,dt,retries,newton_iters,contact_iters,wall_s,stress"),
            "{msg}"
        );
        // The rejected row left no trace.
        assert_eq!(h.len(), 1);
        assert_eq!(h.user_columns(), ["stress".to_string()]);
    }

    #[test]
    fn declared_columns_and_bad_names() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("h.csv");
        let mut h = History::with_columns(&p, &["a", "b"]).unwrap();
        h.push(row(0).with("b", 1.0)).unwrap();
        assert!(h.push(row(1).with("c", 1.0)).is_err());
        assert!(h.push(row(1).with("a", 1.0).with("a", 2.0)).is_err());
        assert!(h.push(row(1).with("time", 1.0)).is_err());
        assert!(History::with_columns(&p, &["x,y"]).is_err());
        assert!(History::with_columns(&p, &[""]).is_err());
        assert!(History::with_columns(&p, &["a", "a"]).is_err());
        h.flush().unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.lines().nth(1).unwrap().ends_with(",,1"), "{text}");
    }

    #[test]
    fn empty_history_still_writes_a_header_and_truncates() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("history.csv");
        let mut h = History::new(&p);
        h.flush().unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "step,time,dt,retries,newton_iters,contact_iters,wall_s\n"
        );
        assert!(History::load(&p).unwrap().is_empty());

        for s in 0..5 {
            h.push(row(s).with("x", s as f64)).unwrap();
        }
        h.truncate_after(2);
        h.flush().unwrap();
        let back = History::load(&p).unwrap();
        assert_eq!(back.len(), 3);
        assert_eq!(back.column("x").unwrap().last().unwrap(), &Some(2.0));
        // Leaves no temporary files.
        let n = std::fs::read_dir(tmp.path()).unwrap().count();
        assert_eq!(n, 1);
    }

    #[test]
    fn load_rejects_malformed_files() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("h.csv");
        std::fs::write(&p, "time,step\n").unwrap();
        assert!(History::load(&p).is_err());
        std::fs::write(
            &p,
            "step,time,dt,retries,newton_iters,contact_iters,wall_s,a\n1,2,3\n",
        )
        .unwrap();
        let err = History::load(&p).unwrap_err().to_string();
        assert!(err.contains(":2:"), "{err}");
        std::fs::write(
            &p,
            "step,time,dt,retries,newton_iters,contact_iters,wall_s\n1,x,3,0,4,5,6\n",
        )
        .unwrap();
        assert!(History::load(&p).is_err());
    }
}
