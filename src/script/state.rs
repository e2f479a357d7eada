//! The run state a script's handles share ([`Shared`]): the scenes built so far, each
//! with its observers, closures and output ([`ScriptScene`]), the parameters, the
//! checkpoint schedule and `--resume` state, and the run's record; and how a failed
//! output write ends the run ([`output_result`]).

use std::cell::{Cell, RefCell};
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use rhai::{FnPtr, Position};

use super::{maps, Progress, RunOptions, ScriptError};
use crate::checkpoint::{self, Checkpoint};
use crate::io::history::History;
use crate::io::run_info::RunInfo;
use crate::output::Output;
use crate::scene::Scene;

/// One `every(interval, fn)` observer.
pub(crate) struct Every {
    pub schedule: crate::run::Schedule,
    pub f: FnPtr,
}

/// Parameters from `param(name, default)` and `--set`.
#[derive(Default)]
pub(crate) struct Params {
    pub sets: Vec<(String, String)>,
    /// Resolved values in first-use order.
    pub resolved: Vec<(String, String)>,
    /// The defaults as the script gave them, in first-use order (for `--params`).
    pub defaults: Vec<(String, rhai::Dynamic)>,
}

/// One scene of a script and what belongs to it alone: its observers, wall closures,
/// progress closure and output directory. A script may build several scenes one after
/// another; `scene(…)` closes the previous one (flushed, read-only from then on).
pub(crate) struct ScriptScene {
    /// 1-based number of the scene in the script.
    pub number: usize,
    /// `name` key of `scene(#{ … })`: the scene writes into `<out>/<name>/`.
    pub name: Option<String>,
    pub scene: Scene,
    /// Created on the first output call or `run_until`.
    pub output: Option<Output>,
    pub every: Vec<Every>,
    pub motions: Vec<(usize, FnPtr)>,
    pub progress: Option<FnPtr>,
    /// Write `contacts.pvd` with each VTK snapshot (`s.write_contacts = true`).
    pub write_contacts: bool,
    /// Float type of the VTK frames (`s.vtk_precision = "float64"`).
    pub vtk_precision: crate::io::vtk::Precision,
    /// A later scene started: this one is read-only (its results can still be read).
    pub closed: bool,
    /// `run_until` was called on this scene (it has an entry in run.ron).
    pub ran: bool,
    /// `--resume`: the scene's `history.csv` as the interrupted run left it, cut at each
    /// restored checkpoint.
    pub on_disk: Option<History>,
}

impl ScriptScene {
    pub fn new(number: usize, name: Option<String>, scene: Scene) -> ScriptScene {
        ScriptScene {
            number,
            name,
            scene,
            output: None,
            every: Vec::new(),
            motions: Vec::new(),
            progress: None,
            write_contacts: false,
            vtk_precision: Default::default(),
            closed: false,
            ran: false,
            on_disk: None,
        }
    }

    /// `scene 2 `h1``, or `scene 1` when unnamed: how messages name the scene.
    pub fn label(&self) -> String {
        match &self.name {
            Some(n) => format!("scene {} `{n}`", self.number),
            None => format!("scene {}", self.number),
        }
    }

    /// The scene's output directory: `<out>/<name>/`, or `<out>/` itself when unnamed.
    pub fn dir(&self, root: &Path) -> PathBuf {
        match &self.name {
            Some(n) => root.join(n),
            None => root.to_path_buf(),
        }
    }

    /// Flushes the output and makes the scene read-only.
    pub fn close(&mut self) -> crate::Result<()> {
        self.closed = true;
        self.every.clear();
        self.motions.clear();
        self.progress = None;
        match self.output.as_mut() {
            Some(o) => o.flush(),
            None => Ok(()),
        }
    }
}

/// Everything a script's handles share.
pub(crate) struct Shared {
    /// The scenes built so far, in order; only the last one can be open.
    pub scenes: Vec<ScriptScene>,
    /// The output directory was prepared (emptiness check, `--force`).
    pub root_ready: bool,
    pub params: Params,
    pub opts: RunOptions,
    pub out_dir: PathBuf,
    pub script_text: String,
    pub sink: Box<dyn FnMut(&Progress)>,
    pub interrupt: Arc<AtomicBool>,
    /// Set when a run failure (not a script error) aborted the script.
    pub failure: Option<ScriptError>,
    pub started: std::time::Instant,
    pub run_info: Option<RunInfo>,
    /// `run_until` is stepping (a nested `run_until` or a new scene is refused).
    pub running: bool,
    /// Checkpoints and `--resume`.
    pub ckpt: Ckpt,
    /// Set while `run_until` steps: Ctrl-C then waits for the end of the step (where a
    /// checkpoint is written) instead of stopping script code at once.
    pub defer_interrupt: Arc<AtomicBool>,
    /// Script operations since the engine last advanced (see [`super::Limits::max_operations`]).
    pub ops: Rc<Cell<u64>>,
    /// Where each closure of the script starts, by its function name (error messages).
    pub closures: std::collections::HashMap<String, Position>,
    /// `--params`: the script's top-level code runs to its first `scene(…)`,
    /// `packing(…)` or `plot(…)` to evaluate computed defaults, printing nothing.
    pub params_only: bool,
}

/// Checkpoint schedule and resume state of a run (see [`crate::checkpoint`]).
#[derive(Default)]
pub(crate) struct Ckpt {
    /// `s.checkpoint_every` (s of simulated time); `None`: with each VTK snapshot.
    pub every: Option<f64>,
    /// Simulated time when the next periodic checkpoint is due (with `every`).
    pub next: f64,
    /// `run_until` calls started so far, over all scenes of the script.
    pub calls: usize,
    /// Index of the scene whose `run_until` ran last (a new scene restarts the
    /// `checkpoint_every` schedule from its own time).
    pub scene: Option<usize>,
    /// This run is a `--resume` (kept after the checkpoint was reached: the scenes
    /// after it replace what the interrupted run left in their folders).
    pub resuming: bool,
    /// `--resume`: set until the checkpoint's `run_until` call is reached.
    pub resume: Option<Resume>,
}

/// What `--resume` restores.
pub(crate) struct Resume {
    pub latest: Checkpoint,
}

impl Shared {
    pub(super) fn new(
        opts: RunOptions,
        out_dir: PathBuf,
        script_text: String,
        sink: Box<dyn FnMut(&Progress)>,
        interrupt: Arc<AtomicBool>,
    ) -> Shared {
        Shared {
            scenes: Vec::new(),
            root_ready: false,
            params: Params {
                sets: opts.sets.clone(),
                resolved: Vec::new(),
                defaults: Vec::new(),
            },
            opts,
            out_dir,
            script_text,
            sink,
            interrupt,
            failure: None,
            started: std::time::Instant::now(),
            run_info: None,
            running: false,
            ckpt: Ckpt::default(),
            defer_interrupt: Arc::new(AtomicBool::new(false)),
            ops: Rc::new(Cell::new(0)),
            closures: Default::default(),
            params_only: false,
        }
    }

    /// The engine advanced (a step was completed, or `run_until` returned to the
    /// script): the operation count of the sandbox restarts.
    pub fn engine_advanced(&self) {
        self.ops.set(0);
    }

    /// The scene built last (the one that runs).
    pub fn current(&self) -> Option<&ScriptScene> {
        self.scenes.last()
    }

    /// Prepares the output directory once (refusing a non-empty one unless `--force`).
    pub fn prepare_root(&mut self) -> crate::Result<()> {
        if !self.root_ready {
            crate::io::atomic::prepare_output_dir(&self.out_dir, self.opts.force)?;
            // A fresh run must not leave an earlier run's checkpoints behind.
            checkpoint::clear(&self.out_dir)?;
            // The script as run: `--resume` runs this copy, so editing the source file
            // cannot break a resume.
            crate::io::atomic::write_atomic(
                self.out_dir.join(super::SCRIPT_COPY),
                self.script_text.as_bytes(),
            )?;
            self.root_ready = true;
        }
        Ok(())
    }

    /// Records the end of the run in run.ron: status, wall time, peak memory and, per
    /// scene, the steps made and the time spent in each stage. Every scene's history is
    /// flushed first; the first write that fails is returned (the later ones are still
    /// tried).
    pub(super) fn finish(&mut self, status: crate::io::run_info::RunStatus) -> crate::Result<()> {
        let wall = self.started.elapsed().as_secs_f64();
        let mut first_err = None;
        for st in self.scenes.iter_mut() {
            if let Some(o) = st.output.as_mut() {
                if let Err(e) = o.flush() {
                    first_err.get_or_insert(e);
                }
            }
        }
        let Some(info) = self.run_info.as_mut() else {
            return first_err.map_or(Ok(()), Err);
        };
        // A run whose last rows could not be written did not finish.
        info.status = match (&first_err, status) {
            (Some(e), crate::io::run_info::RunStatus::Finished) => {
                crate::io::run_info::RunStatus::Failed(format!("writing the output failed: {e}"))
            }
            (_, s) => s,
        };
        info.wall_time_s = wall;
        info.peak_memory_bytes = crate::io::run_info::peak_memory_bytes();
        for st in self.scenes.iter().filter(|s| s.ran) {
            let times: Vec<(String, String)> = super::stage_times(&st.scene)
                .into_iter()
                .map(|(name, t)| (format!("time in {name} (s)"), format!("{t:.3}")))
                .collect();
            if let Some(e) = info.scenes.iter_mut().find(|e| e.number == st.number) {
                e.steps = st.scene.step_count;
                e.plan.details.extend(times.iter().cloned());
            }
            // The top-level plan is the first scene's that ran, as for a one-scene script.
            if info.scenes.first().map(|e| e.number) == Some(st.number) {
                info.plan.details.extend(times);
            }
        }
        if let Err(e) = info.write(&self.out_dir) {
            first_err.get_or_insert(e);
        }
        first_err.map_or(Ok(()), Err)
    }
}

pub(crate) type SharedRef = Rc<RefCell<Shared>>;

/// The result of writing a running scene's output. An I/O error there (a full disk, a
/// quota, a failing device) fails the run, exit status 1, as a failed step does: it is
/// not the script's fault, and what was written before stays readable. On a full disk
/// the message says how to continue once there is space, when a checkpoint exists.
/// Any other error is a script error.
pub(crate) fn output_result<T>(b: &mut Shared, r: crate::Result<T>) -> maps::RResult<T> {
    let e = match r {
        Ok(v) => return Ok(v),
        Err(e @ crate::Error::Io { .. }) => e,
        Err(e) => return maps::engine_result(Err(e)),
    };
    let msg = output_failure(&b.out_dir, &e);
    if b.failure.is_none() {
        b.failure = Some(ScriptError::Run(msg.clone()));
    }
    maps::err(msg)
}

/// The message of a failed output write `e` of the run in `out_dir`.
pub(super) fn output_failure(out_dir: &Path, e: &crate::Error) -> String {
    let mut msg = format!("writing the output failed: {e}");
    if e.is_storage_full() && checkpoint::latest_path(out_dir).is_file() {
        msg += &format!(
            "; once there is space, continue from the last checkpoint with `mpmcd --resume {}`",
            out_dir.display()
        );
    }
    msg
}
