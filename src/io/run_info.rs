//! `run.ron`: what was run, with which parameters and plan, and how it ended.
//!
//! The engine writes it at the start (status [`RunStatus::Running`]) and again at the
//! end ([`RunStatus::Finished`] or [`RunStatus::Failed`]), so a crashed run is
//! recognisable by a `Running` status.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::atomic::write_atomic;
use crate::error::{Error, Result};

/// File name inside the output directory.
pub const RUN_INFO_FILE: &str = "run.ron";
/// The same record as JSON, for readers without a RON parser (Python's `json`).
pub const RUN_JSON_FILE: &str = "run.json";

/// How the run stands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum RunStatus {
    /// Started and not ended (or killed before it could say so).
    Running,
    /// Reached its end condition.
    Finished,
    /// Stopped by an error; the message says why (what was written stays valid).
    Failed(String),
}

impl std::fmt::Display for RunStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunStatus::Running => f.write_str("running"),
            RunStatus::Finished => f.write_str("finished"),
            RunStatus::Failed(m) => write!(f, "failed: {m}"),
        }
    }
}

/// The effects plan as recorded: which stages run, and free-form details
/// (estimated points, nodes, steps, ...).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanInfo {
    /// Names of the stages that run, in pipeline order.
    pub stages: Vec<String>,
    /// `(what, value)` details.
    pub details: Vec<(String, String)>,
}

/// One scene of a script that builds several (`scene(…)` called again after a run).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneInfo {
    /// 1-based number of the scene in the script.
    pub number: usize,
    /// The scene's `name`, if it has one.
    pub name: Option<String>,
    /// Its output directory, relative to the run's (`""`: the run's own).
    pub dir: PathBuf,
    /// Its effects plan (and, once it has run, the time in each stage).
    pub plan: PlanInfo,
    /// Steps made.
    pub steps: u64,
}

/// Contents of `run.ron`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// mpmcd version that ran (`CARGO_PKG_VERSION`).
    pub version: String,
    /// Script path as given on the command line.
    pub script: PathBuf,
    /// FNV-1a 64-bit hash of the script bytes, 16 lowercase hex digits.
    pub script_hash: String,
    /// Resolved script parameters `(name, value)`, defaults and `--set` alike.
    pub parameters: Vec<(String, String)>,
    /// The effects plan (of the first scene that ran).
    pub plan: PlanInfo,
    /// Every scene that ran, in order (one entry for a one-scene script).
    #[serde(default)]
    pub scenes: Vec<SceneInfo>,
    /// Worker threads.
    pub threads: usize,
    /// Wall-clock time of the run so far (s).
    pub wall_time_s: f64,
    /// Peak resident set of the process so far (bytes): `VmHWM` of `/proc/self/status`
    /// on Linux, `None` elsewhere or when it cannot be read (see [`peak_memory_bytes`]).
    #[serde(default)]
    pub peak_memory_bytes: Option<u64>,
    /// How the run stands.
    pub status: RunStatus,
}

/// FNV-1a, 64 bit: a small stable hash to recognise a script (not cryptographic).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// [`fnv1a64`] as 16 lowercase hex digits.
pub fn script_hash(bytes: &[u8]) -> String {
    format!("{:016x}", fnv1a64(bytes))
}

/// The peak resident set size (high-water mark) in bytes from the text of
/// `/proc/<pid>/status`: its `VmHWM:` line, in kB (1024 bytes) as the kernel writes it.
/// `None` when the line is missing or not of the form `VmHWM: <integer> kB`.
pub fn parse_vm_hwm(status: &str) -> Option<u64> {
    let rest = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))?
        .trim();
    let (number, unit) = rest.split_once(char::is_whitespace)?;
    if unit.trim() != "kB" {
        return None;
    }
    number.parse::<u64>().ok()?.checked_mul(1024)
}

/// Peak resident set size of this process so far (bytes): `VmHWM` of
/// `/proc/self/status` on Linux; `None` on other systems or when it cannot be read.
pub fn peak_memory_bytes() -> Option<u64> {
    if cfg!(target_os = "linux") {
        parse_vm_hwm(&std::fs::read_to_string("/proc/self/status").ok()?)
    } else {
        None
    }
}

impl RunInfo {
    /// A running record for `script` (its bytes give the hash); parameters, plan,
    /// threads are filled in by the caller.
    pub fn new(script: impl AsRef<Path>, script_bytes: &[u8]) -> RunInfo {
        RunInfo {
            version: env!("CARGO_PKG_VERSION").to_string(),
            script: script.as_ref().to_path_buf(),
            script_hash: script_hash(script_bytes),
            parameters: Vec::new(),
            plan: PlanInfo::default(),
            scenes: Vec::new(),
            threads: 1,
            wall_time_s: 0.0,
            peak_memory_bytes: None,
            status: RunStatus::Running,
        }
    }

    /// The RON text (pretty).
    pub fn to_ron(&self) -> Result<String> {
        let cfg = ron::ser::PrettyConfig::new().struct_names(true);
        let mut s = ron::ser::to_string_pretty(self, cfg)
            .map_err(|e| Error::Format(format!("run.ron: {e}")))?;
        s.push('\n');
        Ok(s)
    }

    /// The JSON text (pretty): the fields of `run.ron` under the same names;
    /// `parameters` is a list of `[name, value]` pairs, `status` is `"Running"`,
    /// `"Finished"` or `{"Failed": why}` (and so on for the other states).
    pub fn to_json(&self) -> Result<String> {
        let mut s = serde_json::to_string_pretty(self)
            .map_err(|e| Error::Format(format!("run.json: {e}")))?;
        s.push('\n');
        Ok(s)
    }

    /// Writes `DIR/run.ron`, then `DIR/run.json`, each atomically.
    pub fn write(&self, dir: impl AsRef<Path>) -> Result<()> {
        write_atomic(dir.as_ref().join(RUN_INFO_FILE), self.to_ron()?.as_bytes())?;
        write_atomic(dir.as_ref().join(RUN_JSON_FILE), self.to_json()?.as_bytes())
    }

    /// Reads `DIR/run.ron`.
    pub fn read(dir: impl AsRef<Path>) -> Result<RunInfo> {
        let path = dir.as_ref().join(RUN_INFO_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        ron::from_str(&text).map_err(|e| Error::Format(format!("{}: {e}", path.display())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_reference_values() {
        // Published FNV-1a 64 test vectors.
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
        assert_eq!(script_hash(b"a"), "af63dc4c8601ec8c");
    }

    #[test]
    fn vm_hwm_is_read_from_the_status_text() {
        let status = "Name:\tmpmcd\nVmPeak:\t 1234 kB\nVmHWM:\t  948120 kB\nVmRSS:\t 1 kB\n";
        assert_eq!(parse_vm_hwm(status), Some(948_120 * 1024));
        assert_eq!(parse_vm_hwm("VmHWM: 0 kB"), Some(0));
        for garbage in [
            "",
            "VmRSS:\t 100 kB\n",
            "VmHWM:\n",
            "VmHWM:\t lots kB\n",
            "VmHWM:\t -5 kB\n",
            "VmHWM:\t 100 MB\n",
            "VmHWM:\t 100\n",
            "VmHWM:\t 99999999999999999999 kB\n",
        ] {
            assert_eq!(parse_vm_hwm(garbage), None, "{garbage:?}");
        }
    }

    #[test]
    fn run_info_without_peak_memory_still_loads() {
        let mut info = RunInfo::new("a.rhai", b"");
        info.peak_memory_bytes = Some(1 << 20);
        let json = info.to_json().unwrap();
        assert!(json.contains("\"peak_memory_bytes\": 1048576"), "{json}");
        let old_json = json.replace("  \"peak_memory_bytes\": 1048576,\n", "");
        assert_ne!(old_json, json);
        let back: RunInfo = serde_json::from_str(&old_json).unwrap();
        assert_eq!(back.peak_memory_bytes, None);
        let ron = info.to_ron().unwrap();
        let old_ron: String = ron
            .lines()
            .filter(|l| !l.contains("peak_memory_bytes"))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_ne!(old_ron, ron);
        let back: RunInfo = ron::from_str(&old_ron).unwrap();
        assert_eq!(back.peak_memory_bytes, None);
    }

    #[test]
    fn run_info_round_trip() {
        let tmp = tempfile::tempdir().unwrap();
        let mut info = RunInfo::new("scripts/single_disc.rhai", b"let x = 1;");
        info.parameters = vec![("H".into(), "1000000.0".into())];
        info.plan = PlanInfo {
            stages: vec!["p2g".into(), "free_motion".into(), "contact".into()],
            details: vec![("points".into(), "2821".into())],
        };
        info.threads = 2;
        info.write(tmp.path()).unwrap();
        assert_eq!(RunInfo::read(tmp.path()).unwrap(), info);

        info.wall_time_s = 12.5;
        info.peak_memory_bytes = Some(948_120 * 1024);
        info.status = RunStatus::Failed("step 3: \"contact\" did not converge".into());
        info.write(tmp.path()).unwrap();
        let text = std::fs::read_to_string(tmp.path().join(RUN_INFO_FILE)).unwrap();
        assert!(text.contains("RunInfo("), "{text}");
        assert!(text.contains("Failed("), "{text}");
        let back = RunInfo::read(tmp.path()).unwrap();
        assert_eq!(back, info);
        assert_eq!(
            back.status.to_string(),
            "failed: step 3: \"contact\" did not converge"
        );
        // run.json holds the same record (read back independently of the RON path).
        let json = std::fs::read_to_string(tmp.path().join(RUN_JSON_FILE)).unwrap();
        let from_json: RunInfo = serde_json::from_str(&json).unwrap();
        assert_eq!(from_json, info);
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 2);
    }
}
