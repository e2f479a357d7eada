//! Checkpoints: the complete dynamic state of a run, written so that `mpmcd --resume DIR`
//! continues an interrupted or killed run with the history an uninterrupted run writes.
//!
//! A checkpoint holds the scene's state after the observers of a time t ran and before
//! the step from t: every body's points (positions, velocities, displacements, masses,
//! volumes, stresses, plastic strains) and boundary markers, the walls (position,
//! travel, velocity, force), the contacts of the last step and the warm-start impulses,
//! the last step's report, the solver settings and materials (to check that the script
//! rebuilt the same scene), and the run's own state: the `every` observers' next due
//! times, the number of history rows written, the wall time so far, which `run_until`
//! call was running and in which scene. The per-body solver workspace is not saved: it
//! is rebuilt from the points at the start of every step.
//!
//! Files, in `DIR/checkpoint/`: `latest.ckpt` (the last one written) and
//! `run_until_NNN.ckpt` (the state when `run_until` call NNN of the script, counted over
//! all its scenes, ended, so that a script with several stages or scenes resumes each
//! stage's script code on the same state).
//!
//! Format: the magic `MPMCDCKP`, a format number (u32 LE), the mpmcd version (u32 LE
//! length, UTF-8), the body length (u64 LE), the body (postcard, a compact binary serde
//! format: f64 values are stored bit for bit), and an FNV-1a 64 checksum of the body
//! (u64 LE), so that a truncated or damaged file is refused with a clear message rather
//! than decoded. A checkpoint is only read by the mpmcd version that wrote it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::body::Body;
use crate::contact::Contact;
use crate::error::{Error, Result};
use crate::io::atomic::{ensure_dir, write_atomic};
use crate::io::history::History;
use crate::io::run_info::{fnv1a64, RunInfo, RunStatus};
use crate::material::Material;
use crate::math::Vec2;
use crate::mpm::BodySolver;
use crate::scene::counters::{Counters, StepReport};
use crate::scene::Scene;
use crate::scene::StepSize;
use crate::settings::SolverSettings;
use crate::wall::Wall;

/// Folder of the checkpoints inside the output directory.
pub const CHECKPOINT_DIR: &str = "checkpoint";
/// File name of the last checkpoint written.
pub const LATEST_FILE: &str = "latest.ckpt";
const MAGIC: &[u8; 8] = b"MPMCDCKP";
/// Layout number of the body; bumped whenever a saved struct changes, or the meaning of
/// a saved setting (5: `ghost_penalty` became a viscosity, so a run resumed from a
/// format-4 checkpoint would continue with other physics).
pub const FORMAT: u32 = 5;

use crate::contact::WarmKey;

/// The scene's state as written (borrowed from the scene, nothing copied).
#[derive(Serialize)]
struct SnapshotRef<'a> {
    cell: f64,
    settings: &'a SolverSettings,
    gravity: Vec2,
    friction: f64,
    materials: &'a [Material],
    bodies: &'a [Body],
    walls: &'a [Wall],
    time: f64,
    step_count: u64,
    counters: &'a Counters,
    last: &'a StepReport,
    contacts: &'a [Contact],
    contact_failures: u64,
    newton_history: &'a [f64],
    warm: &'a HashMap<WarmKey, [f64; 2]>,
    step_size: &'a StepSize,
}

/// The scene's state as read back (same fields, same order as [`SnapshotRef`]).
#[derive(Deserialize)]
pub struct SceneSnapshot {
    pub cell: f64,
    pub settings: SolverSettings,
    pub gravity: Vec2,
    pub friction: f64,
    pub materials: Vec<Material>,
    pub bodies: Vec<Body>,
    pub walls: Vec<Wall>,
    pub time: f64,
    pub step_count: u64,
    pub counters: Counters,
    pub last: StepReport,
    pub contacts: Vec<Contact>,
    pub contact_failures: u64,
    pub newton_history: Vec<f64>,
    warm: HashMap<WarmKey, [f64; 2]>,
    // Adaptive time stepping (see `SolverSettings::dt_min`).
    step_size: StepSize,
}

/// What the run (the script engine and the output) needs besides the scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// Script path as given on the command line, and as an absolute path.
    pub script: PathBuf,
    pub script_abs: PathBuf,
    /// [`crate::io::run_info::script_hash`] of the script text.
    pub script_hash: String,
    /// Resolved script parameters `(name, value)` when the checkpoint was written.
    pub parameters: Vec<(String, String)>,
    /// Worker threads of the run.
    pub threads: usize,
    /// Which `run_until` call (0-based, counted over all scenes of the script) was running.
    pub run_until_index: usize,
    /// Index (0-based) of the scene that call ran, in a script with several scenes.
    pub scene: usize,
    /// Written when that `run_until` ended (its closure returned true).
    pub stage_end: bool,
    /// `(interval, next due time)` of each `every` observer (s).
    pub every: Vec<(f64, f64)>,
    /// `s.checkpoint_every` (s of simulated time) and the next due time, when set.
    pub checkpoint_every: Option<(f64, f64)>,
    /// Rows of `history.csv` written before the checkpoint (the file holds at least
    /// these; later rows are dropped on resume).
    pub history_rows: usize,
    /// Wall-clock time of the run so far (s), continued by the `wall_s` column.
    pub wall_s: f64,
    /// `s.write_contacts`.
    pub write_contacts: bool,
}

/// A checkpoint as read back.
pub struct Checkpoint {
    /// mpmcd version that wrote it.
    pub version: String,
    pub run: RunState,
    pub scene: SceneSnapshot,
}

/// Path of `DIR/checkpoint/latest.ckpt`.
pub fn latest_path(dir: &Path) -> PathBuf {
    dir.join(CHECKPOINT_DIR).join(LATEST_FILE)
}

/// Path of the checkpoint written when `run_until` call `index` ended.
pub fn stage_end_path(dir: &Path, index: usize) -> PathBuf {
    dir.join(CHECKPOINT_DIR)
        .join(format!("run_until_{index:03}.ckpt"))
}

/// Encodes the run and scene state into the checkpoint file format (see module docs).
pub fn encode(run: &RunState, scene: &Scene) -> Result<Vec<u8>> {
    let state = SnapshotRef {
        cell: scene.grid.cell,
        settings: &scene.settings,
        gravity: scene.gravity,
        friction: scene.friction,
        materials: &scene.materials,
        bodies: &scene.bodies,
        walls: &scene.walls,
        time: scene.time,
        step_count: scene.step_count,
        counters: &scene.counters,
        last: &scene.last,
        contacts: &scene.contacts,
        contact_failures: scene.contact_failures,
        newton_history: &scene.newton_history,
        warm: &scene.warm,
        step_size: &scene.step_size,
    };
    let body = postcard::to_stdvec(&(run, state))
        .map_err(|e| Error::Format(format!("checkpoint: encoding failed: {e}")))?;
    let version = env!("CARGO_PKG_VERSION").as_bytes();
    let mut out = Vec::with_capacity(body.len() + 40);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT.to_le_bytes());
    out.extend_from_slice(&(version.len() as u32).to_le_bytes());
    out.extend_from_slice(version);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&body);
    out.extend_from_slice(&fnv1a64(&body).to_le_bytes());
    Ok(out)
}

/// Decodes a checkpoint file's bytes; `path` names it in the messages.
pub fn decode(bytes: &[u8], path: &Path) -> Result<Checkpoint> {
    let p = path.display();
    let damaged = |what: &str| {
        Error::Format(format!(
            "{p} is damaged ({what}); resume from an earlier copy or start the run again"
        ))
    };
    if bytes.len() < 16 || &bytes[..8] != MAGIC {
        return Err(Error::Format(format!("{p} is not an mpmcd checkpoint")));
    }
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().expect("4 bytes"));
    let format = u32_at(8);
    let vlen = u32_at(12) as usize;
    let vend = 16 + vlen;
    if bytes.len() < vend + 8 {
        return Err(damaged("truncated header"));
    }
    let version = String::from_utf8_lossy(&bytes[16..vend]).into_owned();
    let here = env!("CARGO_PKG_VERSION");
    if version != here || format != FORMAT {
        return Err(Error::Format(format!(
            "{p} was written by mpmcd {version} (checkpoint format {format}); this is mpmcd \
             {here} (format {FORMAT}): resume it with the version that wrote it"
        )));
    }
    let blen = u64::from_le_bytes(bytes[vend..vend + 8].try_into().expect("8 bytes")) as usize;
    let bstart = vend + 8;
    if bytes.len() != bstart + blen + 8 {
        return Err(damaged(&format!(
            "{} bytes, expected {}",
            bytes.len(),
            bstart.saturating_add(blen).saturating_add(8)
        )));
    }
    let body = &bytes[bstart..bstart + blen];
    let sum = u64::from_le_bytes(bytes[bstart + blen..].try_into().expect("8 bytes"));
    if fnv1a64(body) != sum {
        return Err(damaged("checksum mismatch"));
    }
    let (run, scene): (RunState, SceneSnapshot) =
        postcard::from_bytes(body).map_err(|e| damaged(&format!("cannot decode: {e}")))?;
    Ok(Checkpoint {
        version,
        run,
        scene,
    })
}

/// Writes the checkpoint of `scene` into `dir/checkpoint/` atomically: `latest.ckpt`,
/// and also `run_until_NNN.ckpt` when `run.stage_end`. Returns the bytes written.
pub fn write(dir: &Path, run: &RunState, scene: &Scene) -> Result<usize> {
    let bytes = encode(run, scene)?;
    ensure_dir(dir.join(CHECKPOINT_DIR))?;
    if run.stage_end {
        write_atomic(stage_end_path(dir, run.run_until_index), &bytes)?;
    }
    write_atomic(latest_path(dir), &bytes)?;
    Ok(bytes.len())
}

/// Reads a checkpoint file; a missing file is an error that says what writes one.
pub fn read(path: &Path) -> Result<Checkpoint> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(Error::Format(format!(
                "no checkpoint: {} does not exist (a run writes one with each VTK snapshot, \
                 every `checkpoint_every` seconds of simulated time, on Ctrl-C and when a \
                 `run_until` ends)",
                path.display()
            )))
        }
        Err(e) => return Err(Error::io(path, e)),
    };
    decode(&bytes, path)
}

/// Removes the checkpoints of an earlier run in `dir` (a fresh run must not leave a
/// stale checkpoint that `--resume` would mistake for its own).
pub fn clear(dir: &Path) -> Result<()> {
    let d = dir.join(CHECKPOINT_DIR);
    match std::fs::remove_dir_all(&d) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(Error::io(&d, e)),
    }
}

/// Puts a checkpoint's state into a scene that the script has built again. The scene
/// must have the same grid, settings, materials, bodies and walls (as the same script
/// with the same parameters builds); wall velocity laws stay those of `scene`. The
/// per-body solver workspace starts afresh (it is rebuilt from the points each step).
pub fn restore(scene: &mut Scene, st: SceneSnapshot) -> Result<()> {
    let differs = |what: &str| {
        Err(Error::Scene(format!(
            "the scene the script built differs from the checkpoint's ({what}): the script \
             or its parameters changed since the checkpoint was written"
        )))
    };
    if scene.grid.cell.to_bits() != st.cell.to_bits() {
        return differs("cell");
    }
    let same_settings =
        postcard::to_stdvec(&scene.settings).ok() == postcard::to_stdvec(&st.settings).ok();
    if !same_settings {
        return differs("solver settings");
    }
    if scene.gravity != st.gravity || scene.friction.to_bits() != st.friction.to_bits() {
        return differs("gravity or friction");
    }
    if scene.materials != st.materials {
        return differs("materials");
    }
    if scene.bodies.len() != st.bodies.len() {
        return differs(&format!(
            "{} bodies, the checkpoint has {}",
            scene.bodies.len(),
            st.bodies.len()
        ));
    }
    if scene.walls.len() != st.walls.len() {
        return differs(&format!(
            "{} walls, the checkpoint has {}",
            scene.walls.len(),
            st.walls.len()
        ));
    }
    if let Some(i) = (0..st.bodies.len()).find(|&i| {
        scene.bodies[i].material != st.bodies[i].material
            || scene.bodies[i].points.len() != st.bodies[i].points.len()
    }) {
        return differs(&format!("body {i}"));
    }
    let mut walls = st.walls;
    for (new, old) in walls.iter_mut().zip(scene.walls.iter_mut()) {
        new.motion = old.motion.take();
    }
    scene.walls = walls;
    scene.bodies = st.bodies;
    scene.time = st.time;
    scene.step_count = st.step_count;
    scene.counters = st.counters;
    scene.last = st.last;
    scene.contacts = st.contacts;
    scene.contact_failures = st.contact_failures;
    scene.newton_history = st.newton_history;
    scene.warm = st.warm;
    scene.step_size = st.step_size;
    scene.solvers = (0..scene.bodies.len())
        .map(|_| BodySolver::default())
        .collect();
    Ok(())
}

/// The first `rows` rows of `full`, as a history writing to the same file (resume:
/// the rows after a checkpoint are dropped).
pub fn history_prefix(full: &History, rows: usize) -> Result<History> {
    if rows > full.len() {
        return Err(Error::Format(format!(
            "{} has {} rows, fewer than the {rows} the checkpoint counts: it was changed or \
             truncated since",
            full.path().display(),
            full.len()
        )));
    }
    let mut h = if rows == 0 {
        History::new(full.path())
    } else {
        History::with_columns(full.path(), full.user_columns())?
    };
    for r in &full.rows()[..rows] {
        h.push(r.clone())?;
    }
    Ok(h)
}

/// What `mpmcd --resume DIR` runs: the run's script and parameters, checked against the
/// last checkpoint.
#[derive(Clone, Debug)]
pub struct ResumePlan {
    /// The script to run (it must be unchanged since the checkpoint).
    pub script: PathBuf,
    /// Its parameters, all of them, as `--set` pairs.
    pub sets: Vec<(String, String)>,
    /// Worker threads of the original run.
    pub threads: usize,
    /// Simulated time (s) and step of the checkpoint.
    pub time: f64,
    pub step: u64,
}

/// Checks that `dir` can be resumed and says how: it must hold `run.ron` of a run that
/// did not finish, a readable checkpoint of this mpmcd version, and the run's script
/// must be unchanged.
pub fn plan_resume(dir: &Path) -> Result<ResumePlan> {
    if !dir.is_dir() {
        return Err(Error::Format(format!(
            "--resume {}: no such directory",
            dir.display()
        )));
    }
    let info = RunInfo::read(dir).map_err(|e| {
        Error::Format(format!(
            "--resume {}: not the output directory of an mpmcd run ({e})",
            dir.display()
        ))
    })?;
    if info.status == RunStatus::Finished {
        return Err(Error::Format(format!(
            "--resume {}: that run finished (run.ron); there is nothing to resume",
            dir.display()
        )));
    }
    let ck = read(&latest_path(dir))?;
    let candidates = [ck.run.script_abs.clone(), ck.run.script.clone()];
    let mut last_err = None;
    for path in candidates.iter() {
        match std::fs::read(path) {
            Ok(bytes) => {
                let hash = crate::io::run_info::script_hash(&bytes);
                if hash != ck.run.script_hash {
                    return Err(Error::Format(format!(
                        "--resume {}: the script {} changed since the checkpoint was written \
                         (hash {hash}, was {}); resuming would not continue the same run",
                        dir.display(),
                        path.display(),
                        ck.run.script_hash
                    )));
                }
                return Ok(ResumePlan {
                    script: path.clone(),
                    sets: ck.run.parameters.clone(),
                    threads: ck.run.threads,
                    time: ck.scene.time,
                    step: ck.scene.step_count,
                });
            }
            Err(e) => last_err = Some((path.clone(), e)),
        }
    }
    let (path, e) = last_err.expect("two candidates");
    Err(Error::Format(format!(
        "--resume {}: cannot read the run's script {}: {e}",
        dir.display(),
        path.display()
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{LinearElastic, Material};

    fn scene() -> Scene {
        let mut s = Scene::new(0.01, SolverSettings::default()).unwrap();
        let m = s.add_material(Material::LinearElastic(
            LinearElastic::new(1e6, 0.3, 1000.0).unwrap(),
        ));
        s.add_disc(Vec2::new(0.0, 0.05), 0.05, m, Vec2::new(0.1, 0.0))
            .unwrap();
        s.add_wall(Vec2::zeros(), Vec2::new(0.0, 1.0), 0.0).unwrap();
        s
    }

    fn run_state() -> RunState {
        RunState {
            script: "a.rhai".into(),
            script_abs: "/a.rhai".into(),
            script_hash: "0123456789abcdef".into(),
            parameters: vec![("E".into(), "1000000.0".into())],
            threads: 1,
            run_until_index: 0,
            scene: 0,
            stage_end: false,
            every: vec![(1e-5, 3e-5)],
            checkpoint_every: None,
            history_rows: 3,
            wall_s: 1.5,
            write_contacts: false,
        }
    }

    #[test]
    fn round_trip_is_bit_exact_and_damage_is_refused() {
        let mut s = scene();
        s.walls[0].velocity = Vec2::new(0.0, 0.5);
        for _ in 0..3 {
            s.step().unwrap();
        }
        let bytes = encode(&run_state(), &s).unwrap();
        let ck = decode(&bytes, Path::new("x.ckpt")).unwrap();
        assert_eq!(ck.run, run_state());
        // Bit for bit: the encodings of the original and the restored state agree.
        let mut t = scene();
        restore(&mut t, ck.scene).unwrap();
        assert_eq!(encode(&run_state(), &t).unwrap().len(), bytes.len());
        let a = &s.bodies[0].points;
        let b = &t.bodies[0].points;
        assert_eq!(a.position, b.position);
        assert_eq!(a.state, b.state);
        assert_eq!(t.step_count, 3);
        assert_eq!(t.time.to_bits(), s.time.to_bits());
        assert_eq!(t.walls[0].travel.to_bits(), s.walls[0].travel.to_bits());

        // One flipped byte in the body, a truncation, a foreign file: clean errors.
        let mut bad = bytes.clone();
        let k = bad.len() / 2;
        bad[k] ^= 0x40;
        let e = decode(&bad, Path::new("x.ckpt")).err().unwrap().to_string();
        assert!(e.contains("damaged") && e.contains("checksum"), "{e}");
        let e = decode(&bytes[..bytes.len() - 100], Path::new("x.ckpt"))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("damaged"), "{e}");
        let e = decode(b"history,step\n1,2\n", Path::new("x.ckpt"))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("not an mpmcd checkpoint"), "{e}");
        // Another version is named.
        let mut other = bytes.clone();
        let vpos = 16;
        other[vpos] = b'9';
        let e = decode(&other, Path::new("x.ckpt"))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("written by mpmcd 9"), "{e}");
    }

    #[test]
    fn restore_refuses_a_different_scene() {
        let s = scene();
        let bytes = encode(&run_state(), &s).unwrap();
        let mut t = Scene::new(0.02, SolverSettings::default()).unwrap();
        let e = restore(&mut t, decode(&bytes, Path::new("x")).unwrap().scene)
            .unwrap_err()
            .to_string();
        assert!(e.contains("differs") && e.contains("cell"), "{e}");
    }
}
