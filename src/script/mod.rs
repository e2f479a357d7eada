//! Rhai bindings: the only place that knows Rhai. A script builds a scene with materials,
//! discs and walls, schedules observers with `every`, records history rows, and runs with
//! `run_until`; wall velocities are Rhai closures, so a loading path needs no recompiling.
//! See docs/scripting.md for every function, key, unit and default.

mod api;
mod driver;
mod errors;
mod handles;
pub mod maps;
mod params;
mod plan;

pub use params::{list_params, ParamInfo, ParamList};

use std::cell::{Cell, RefCell};
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use rhai::{Engine, EvalAltResult, FnPtr, Position};

use crate::checkpoint::{self, Checkpoint, RunState};
use crate::io::history::History;
use crate::io::run_info::RunInfo;
use crate::output::Output;
use crate::scene::Scene;

/// Sandbox limits of the script engine (CLI-overridable).
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Rhai operations between two engine advances, callbacks included: the count
    /// restarts at 0 when the engine completes a step and when `run_until` returns, so
    /// a script, or a callback, that runs on without letting the engine advance is
    /// stopped, however long the run. 0: no limit.
    pub max_operations: u64,
    /// Depth of nested function calls.
    pub max_call_levels: usize,
    /// Length of a string (bytes; 0: no limit).
    pub max_string_size: usize,
    /// Elements of an array (0: no limit).
    pub max_array_size: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_operations: DEFAULT_MAX_OPERATIONS,
            max_call_levels: 64,
            max_string_size: 1 << 20,
            max_array_size: 10_000_000,
        }
    }
}

/// Default of [`Limits::max_operations`]: 2×10⁷ Rhai operations between two engine
/// steps, about one second of a tight script loop (docs/scripting.md, "Sandbox");
/// `compaction.rhai` on 30 discs needs under 2000 between two steps.
pub const DEFAULT_MAX_OPERATIONS: u64 = 20_000_000;

/// How to run a script.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub script: PathBuf,
    /// `--set NAME=VALUE` pairs.
    pub sets: Vec<(String, String)>,
    /// Output directory (default `out/<script stem>/`).
    pub out: Option<PathBuf>,
    /// Overwrite a non-empty output directory.
    pub force: bool,
    /// Print the plan and the work estimate, do not step.
    pub plan_only: bool,
    pub limits: Limits,
    /// Worker threads (recorded in run.ron).
    pub threads: usize,
}

/// What the progress bar shows.
#[derive(Clone, Debug, Default)]
pub struct Progress {
    pub time: f64,
    pub step: u64,
    /// Fraction done in [0, 1], when the script gives one (`s.progress = |st| …`).
    pub fraction: Option<f64>,
    /// Extra text from the script's progress closure.
    pub message: String,
    /// Which scene runs (`scene 2 `h1``), in a script with several or named scenes.
    pub scene: Option<String>,
}

/// How a script ended.
#[derive(Debug)]
pub enum Outcome {
    Finished {
        steps: u64,
        out_dir: Option<PathBuf>,
        /// Wall time per stage (s), in pipeline order.
        stages: Vec<(String, f64)>,
        /// Failed step attempts retried with a smaller step, by cause, over all scenes.
        retries: Vec<(String, u64)>,
    },
    Planned,
}

/// Why a script did not finish; each maps to an exit status.
#[derive(Debug)]
pub enum ScriptError {
    /// Bad command line (exit 2).
    Usage(String),
    /// Error in the script: syntax, type, unknown key, out-of-range parameter (exit 2).
    Script(String),
    /// The simulation failed; what was written stays valid (exit 1).
    Run(String),
    /// Ctrl-C (exit 130).
    Interrupted(String),
}

impl ScriptError {
    pub fn exit_code(&self) -> i32 {
        match self {
            ScriptError::Usage(_) | ScriptError::Script(_) => 2,
            ScriptError::Run(_) => 1,
            ScriptError::Interrupted(_) => 130,
        }
    }

    pub fn message(&self) -> &str {
        match self {
            ScriptError::Usage(m)
            | ScriptError::Script(m)
            | ScriptError::Run(m)
            | ScriptError::Interrupted(m) => m,
        }
    }
}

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
    /// Script operations since the engine last advanced (see [`Limits::max_operations`]).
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
    fn new(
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
                self.out_dir.join(SCRIPT_COPY),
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
    fn finish(&mut self, status: crate::io::run_info::RunStatus) -> crate::Result<()> {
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
            let times: Vec<(String, String)> = stage_times(&st.scene)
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
fn output_failure(out_dir: &Path, e: &crate::Error) -> String {
    let mut msg = format!("writing the output failed: {e}");
    if e.is_storage_full() && checkpoint::latest_path(out_dir).is_file() {
        msg += &format!(
            "; once there is space, continue from the last checkpoint with `mpmcd --resume {}`",
            out_dir.display()
        );
    }
    msg
}

/// How the command line writes a script's `print`/`debug` lines: it runs the closure it
/// is given with its progress bar cleared (so the lines never land inside the bar).
type LineGuard = Box<dyn Fn(&mut dyn FnMut()) + Send + Sync>;
static LINE_GUARD: std::sync::OnceLock<LineGuard> = std::sync::OnceLock::new();

/// Sets how `print`/`debug` lines are written around a progress display (once per
/// process; later calls are ignored).
pub fn set_line_guard(guard: impl Fn(&mut dyn FnMut()) + Send + Sync + 'static) {
    let _ = LINE_GUARD.set(Box::new(guard));
}

fn with_terminal_lines(mut write: impl FnMut()) {
    match LINE_GUARD.get() {
        Some(g) => g(&mut write),
        None => write(),
    }
}

/// The copy of the script in the output directory.
pub const SCRIPT_COPY: &str = "script.rhai";

/// Default output directory: `out/<script stem>/`.
pub fn default_out_dir(script: &Path) -> PathBuf {
    let stem = script
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "run".into());
    PathBuf::from("out").join(stem)
}

/// `file:line:column: message` for a Rhai error (without the engine's name lists; see
/// [`run`] for the full messages).
pub fn format_error(file: &Path, e: &EvalAltResult) -> String {
    errors::format_error(file, e, None, &Limits::default(), None)
}

/// Token of the `ErrorTerminated` raised when Ctrl-C arrives while script code runs.
pub(crate) const INTERRUPTED: &str = "mpmcd-interrupted";

/// Builds the sandboxed engine with the mpmcd API registered.
pub(crate) fn build_engine(shared: &SharedRef, limits: &Limits) -> Engine {
    let mut engine = Engine::new();
    // Operations are counted by `on_progress` below, between engine advances, not by
    // Rhai over the whole evaluation.
    engine.set_max_operations(0);
    engine.set_max_call_levels(limits.max_call_levels);
    engine.set_max_string_size(limits.max_string_size);
    engine.set_max_array_size(limits.max_array_size);
    engine.set_max_map_size(100_000);
    engine.set_max_expr_depths(256, 128);
    // No file access from scripts: no module imports, no eval of generated code.
    engine.set_module_resolver(rhai::module_resolvers::DummyModuleResolver::new());
    engine.disable_symbol("eval");
    // One count of operations, callbacks included, since the engine last advanced
    // (`Shared::engine_advanced`). Ctrl-C also stops script code outside `run_until`.
    let flag = shared.borrow().interrupt.clone();
    let defer = shared.borrow().defer_interrupt.clone();
    let ops = shared.borrow().ops.clone();
    let max_ops = limits.max_operations;
    engine.on_progress(move |_| {
        use std::sync::atomic::Ordering::Relaxed;
        if flag.load(Relaxed) && !defer.load(Relaxed) {
            return Some(rhai::Dynamic::from(INTERRUPTED.to_string()));
        }
        let n = ops.get() + 1;
        ops.set(n);
        if max_ops > 0 && n > max_ops {
            return Some(rhai::Dynamic::from(errors::OPERATIONS.to_string()));
        }
        None
    });
    // `print` and `debug` must not panic when stdout or stderr is closed (`| head`);
    // `--params` prints nothing of the script's.
    let quiet = shared.borrow().params_only;
    engine.on_print(move |s| {
        use std::io::Write;
        if quiet {
            return;
        }
        with_terminal_lines(|| {
            let _ = writeln!(std::io::stdout(), "{s}");
        });
    });
    let file = shared.borrow().opts.script.display().to_string();
    engine.on_debug(move |s, _, pos| {
        use std::io::Write;
        if quiet {
            return;
        }
        with_terminal_lines(|| {
            let _ = writeln!(std::io::stderr(), "{file}:{pos:?}: {s}");
        });
    });
    api::register(&mut engine, shared);
    engine
}

/// Signatures of the registered mpmcd API (`include_std`: also Rhai's standard library),
/// as Rhai prints them, e.g. `add_disc(_: Scene, _: Map) -> Body`.
pub fn api_signatures(include_std: bool) -> Vec<String> {
    let shared: SharedRef = Rc::new(RefCell::new(Shared::new(
        RunOptions {
            script: PathBuf::from("none.rhai"),
            sets: Vec::new(),
            out: None,
            force: false,
            plan_only: true,
            limits: Limits::default(),
            threads: 1,
        },
        PathBuf::from("out"),
        String::new(),
        Box::new(|_| {}),
        Arc::new(AtomicBool::new(false)),
    )));
    build_engine(&shared, &Limits::default()).gen_fn_signatures(include_std)
}

/// Runs a script to the end.
pub fn run(
    opts: RunOptions,
    sink: Box<dyn FnMut(&Progress)>,
    interrupt: Arc<AtomicBool>,
) -> Result<Outcome, ScriptError> {
    run_with(opts, None, sink, interrupt)
}

/// `mpmcd --resume`: runs the script again (`opts` from [`checkpoint::plan_resume`],
/// `opts.out` the run's directory); when it reaches the `run_until` of the last
/// checkpoint, the checkpointed state replaces the scene and the run continues, with
/// `history.csv` and the VTK series cut at the checkpoint and continued.
pub fn resume(
    opts: RunOptions,
    sink: Box<dyn FnMut(&Progress)>,
    interrupt: Arc<AtomicBool>,
) -> Result<Outcome, ScriptError> {
    let dir = opts
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(&opts.script));
    let latest = checkpoint::read(&checkpoint::latest_path(&dir))
        .map_err(|e| ScriptError::Usage(e.to_string()))?;
    run_with(opts, Some(Resume { latest }), sink, interrupt)
}

fn run_with(
    opts: RunOptions,
    resume: Option<Resume>,
    sink: Box<dyn FnMut(&Progress)>,
    interrupt: Arc<AtomicBool>,
) -> Result<Outcome, ScriptError> {
    let text = std::fs::read_to_string(&opts.script).map_err(|e| {
        ScriptError::Usage(format!("cannot read script {}: {e}", opts.script.display()))
    })?;
    let out_dir = opts
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(&opts.script));
    let limits = opts.limits;
    let plan_only = opts.plan_only;
    let shared: SharedRef = Rc::new(RefCell::new(Shared::new(
        opts.clone(),
        out_dir,
        text.clone(),
        sink,
        interrupt,
    )));
    {
        let mut b = shared.borrow_mut();
        // The interrupted run's directory is reused as it is (no emptiness check).
        b.ckpt.resuming = resume.is_some();
        b.root_ready = resume.is_some();
        b.ckpt.resume = resume;
    }
    let mut engine = build_engine(&shared, &limits);
    // The script as written (its parameters, its closures), then as it runs.
    let tree = params::syntax_tree(&mut engine, &text);
    let fmt = |e: &EvalAltResult| {
        errors::format_error(&opts.script, e, Some(&engine), &limits, Some(&text))
    };
    let tree = tree.map_err(|e| ScriptError::Script(fmt(&e.into())))?;
    let ast = engine
        .compile(&text)
        .map_err(|e| ScriptError::Script(fmt(&e.into())))?;
    shared.borrow_mut().closures = errors::closure_positions(&tree);
    let declared = params::declared(&tree);
    for (k, _) in &opts.sets {
        if !declared.contains(k) {
            let hint = maps::suggestion(k, declared.iter().map(|s| s.as_str()))
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            return Err(ScriptError::Usage(format!(
                "unknown --set name `{k}`{hint}; the script's parameters are: {}",
                if declared.is_empty() {
                    "(none)".to_string()
                } else {
                    declared.join(", ")
                }
            )));
        }
    }
    // A panic is a bug in mpmcd, not in the script: it ends the run as a failure (the
    // panic hook has printed where), and what was written stays valid.
    let result =
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| engine.run_ast(&ast))) {
            Ok(r) => r,
            Err(payload) => {
                let what = payload
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                let msg = format!("internal error (a bug in mpmcd, please report it): {what}");
                if let Ok(mut sh) = shared.try_borrow_mut() {
                    sh.failure = Some(ScriptError::Run(msg.clone()));
                }
                Err(Box::new(EvalAltResult::ErrorRuntime(
                    msg.into(),
                    Position::NONE,
                )))
            }
        };
    let mut sh = shared.borrow_mut();
    match result {
        Ok(()) => {
            if plan_only {
                return Ok(Outcome::Planned);
            }
            // A run failure the script caught with try/catch still fails the run.
            if let Some(f) = sh.failure.take() {
                let status = crate::io::run_info::RunStatus::Failed(f.message().to_string());
                let _ = sh.finish(status);
                return Err(f);
            }
            if let Some(r) = sh.ckpt.resume.as_ref() {
                return Err(ScriptError::Usage(format!(
                    "--resume: the script ended before its run_until call {} (0-based), \
                     where the checkpoint was written",
                    r.latest.run.run_until_index
                )));
            }
            // The last rows and run.ron's status: a failure to write them fails the run.
            if let Err(e) = sh.finish(crate::io::run_info::RunStatus::Finished) {
                return Err(ScriptError::Run(output_failure(&sh.out_dir, &e)));
            }
            Ok(Outcome::Finished {
                steps: sh.scenes.iter().map(|s| s.scene.step_count).sum(),
                stages: total_stage_times(sh.scenes.iter().map(|s| &s.scene)),
                retries: total_retry_causes(sh.scenes.iter().map(|s| &s.scene)),
                out_dir: sh.root_ready.then(|| sh.out_dir.clone()),
            })
        }
        Err(e) => {
            if let EvalAltResult::ErrorTerminated(tok, _) = errors::innermost(&e) {
                if tok.to_string() == handles::PLAN_DONE {
                    return Ok(Outcome::Planned);
                }
                if tok.to_string() == INTERRUPTED && sh.failure.is_none() {
                    let step = sh.current().map(|s| s.scene.step_count).unwrap_or(0);
                    sh.failure = Some(ScriptError::Interrupted(format!(
                        "stopped by the user (Ctrl-C) at step {step}"
                    )));
                }
            }
            if let Some(f) = sh.failure.take() {
                let status = match &f {
                    ScriptError::Interrupted(m) => {
                        crate::io::run_info::RunStatus::Failed(format!("interrupted: {m}"))
                    }
                    other => crate::io::run_info::RunStatus::Failed(other.message().to_string()),
                };
                let _ = sh.finish(status);
                return Err(f);
            }
            let msg = fmt(&e);
            let _ = sh.finish(crate::io::run_info::RunStatus::Failed(msg.clone()));
            Err(ScriptError::Script(msg))
        }
    }
}

/// Seconds per stage summed over several scenes, in pipeline order.
fn total_stage_times<'a>(scenes: impl Iterator<Item = &'a Scene>) -> Vec<(String, f64)> {
    let mut out: Vec<(String, f64)> = Vec::new();
    for s in scenes {
        for (name, t) in stage_times(s) {
            crate::scene::tally(&mut out, &name, t);
        }
    }
    let order = |n: &str| {
        crate::pipeline::Stage::ALL
            .iter()
            .position(|st| st.name() == n)
            .unwrap_or(usize::MAX)
    };
    out.sort_by_key(|(n, _)| order(n));
    out
}

/// Failed step attempts retried with a smaller step, by cause, summed over `scenes`.
fn total_retry_causes<'a>(scenes: impl Iterator<Item = &'a Scene>) -> Vec<(String, u64)> {
    let mut out = Vec::new();
    for s in scenes {
        for (cause, n) in &s.retry_causes {
            crate::scene::tally(&mut out, cause, *n);
        }
    }
    out
}

/// Seconds spent in each stage that ran.
pub fn stage_times(s: &Scene) -> Vec<(String, f64)> {
    crate::pipeline::Stage::ALL
        .iter()
        .filter(|st| s.counters.calls(**st) > 0)
        .map(|st| (st.name().to_string(), s.counters.seconds(*st)))
        .collect()
}

pub(crate) fn terminate<T>(token: &str) -> Result<T, Box<EvalAltResult>> {
    Err(Box::new(EvalAltResult::ErrorTerminated(
        rhai::Dynamic::from(token.to_string()),
        Position::NONE,
    )))
}

/// Creates the output of scene `idx` on first use, in its folder (the run's directory
/// prepared by [`Shared::prepare_root`]). On `--resume`, the interrupted run's folders
/// are reopened: a scene before the checkpoint's is finished and its files are kept
/// whole (flushing stays held: the replay writes the same rows and frames again); the
/// checkpoint's scene is cut at the checkpoint's step; a scene after it starts afresh.
pub(crate) fn open_output(b: &mut Shared, idx: usize) -> crate::Result<Output> {
    let st = &b.scenes[idx];
    let dir = st.dir(&b.out_dir);
    let named = st.name.is_some();
    if let Some(r) = b.ckpt.resume.as_ref() {
        let at = r.latest.run.scene;
        if idx > at {
            return Err(crate::Error::Scene(format!(
                "--resume: the script built {} before reaching the checkpoint's run_until \
                 call in scene {}: the run cannot be continued",
                st.label(),
                at + 1
            )));
        }
        let step = if idx < at {
            u64::MAX
        } else {
            r.latest.scene.step_count
        };
        let (out, on_disk) = Output::reopen(&dir, step)?;
        b.scenes[idx].on_disk = on_disk;
        return Ok(out);
    }
    // A named scene's own folder is prepared like the run's (a leftover of an earlier
    // run needs --force; after a resumed checkpoint, the interrupted run's is replaced).
    let force = b.opts.force || b.ckpt.resuming;
    if named {
        Output::create(&dir, force)
    } else {
        Output::open(&dir)
    }
}

/// Writes a checkpoint of scene `idx` as it stands (between steps) into
/// `<out>/checkpoint/`: its `history.csv` is flushed first, so that it holds every row
/// the checkpoint counts. Nothing is written while `--resume` replays the script up to
/// its checkpoint.
pub(crate) fn write_checkpoint(sh: &SharedRef, idx: usize, stage_end: bool) -> crate::Result<()> {
    let mut b = sh.borrow_mut();
    let b = &mut *b;
    if b.ckpt.resume.is_some() {
        return Ok(());
    }
    let st = &mut b.scenes[idx];
    let Some(out) = st.output.as_mut() else {
        return Ok(());
    };
    out.flush()?;
    let run = RunState {
        script: b.opts.script.clone(),
        script_abs: b
            .opts
            .script
            .canonicalize()
            .unwrap_or_else(|_| b.opts.script.clone()),
        script_hash: crate::io::run_info::script_hash(b.script_text.as_bytes()),
        parameters: b.params.resolved.clone(),
        threads: b.opts.threads,
        run_until_index: b.ckpt.calls.saturating_sub(1),
        scene: idx,
        stage_end,
        every: st
            .every
            .iter()
            .map(|e| (e.schedule.interval, e.schedule.next))
            .collect(),
        checkpoint_every: b.ckpt.every.map(|iv| (iv, b.ckpt.next)),
        history_rows: out.history().len(),
        wall_s: out.wall_seconds(),
        write_contacts: st.write_contacts,
    };
    checkpoint::write(&b.out_dir, &run, &st.scene)?;
    out.frames_since_checkpoint = 0;
    Ok(())
}

/// The periodic checkpoint of scene `idx`, between steps: after each VTK snapshot by
/// default, or every `s.checkpoint_every` seconds of simulated time when set (0: none).
pub(crate) fn maybe_checkpoint(sh: &SharedRef, idx: usize) -> crate::Result<()> {
    let due = {
        let mut b = sh.borrow_mut();
        let b = &mut *b;
        let st = &b.scenes[idx];
        let Some(out) = st.output.as_ref() else {
            return Ok(());
        };
        let scene = &st.scene;
        match b.ckpt.every {
            None => out.frames_since_checkpoint > 0,
            Some(iv) if iv > 0.0 => {
                let mut s = crate::run::Schedule {
                    interval: iv,
                    next: b.ckpt.next,
                };
                let due = s.due(scene.time, scene.settings.dt);
                b.ckpt.next = s.next;
                due
            }
            Some(_) => false,
        }
    };
    if due {
        write_checkpoint(sh, idx, false)
    } else {
        Ok(())
    }
}

/// Called when `run_until` of scene `idx` starts, after its output exists: counts the
/// call (over all scenes of the script) and, on `--resume`, puts a checkpointed state
/// into the scene. Before the checkpoint's own `run_until` call, that is the state at
/// the end of the call (so that the script code between stages, and later scenes, see
/// what they saw), and the call returns at once (`true`); at that call, the checkpoint
/// itself, after which the run continues (`false` unless the checkpoint was written at
/// the end of the call).
pub(crate) fn at_run_until(sh: &SharedRef, idx: usize) -> crate::Result<bool> {
    let mut b = sh.borrow_mut();
    let b = &mut *b;
    let index = b.ckpt.calls;
    b.ckpt.calls += 1;
    // A later scene restarts the `checkpoint_every` schedule from its own time (each
    // scene's clock starts at 0).
    if b.ckpt.scene.is_some_and(|p| p != idx) {
        if let Some(iv) = b.ckpt.every {
            b.ckpt.next = b.scenes[idx].scene.time + iv;
        }
    }
    b.ckpt.scene = Some(idx);
    let Some(k) = b.ckpt.resume.as_ref().map(|r| r.latest.run.run_until_index) else {
        return Ok(false);
    };
    if index < k {
        let ck = checkpoint::read(&checkpoint::stage_end_path(&b.out_dir, index))?;
        apply_checkpoint(b, idx, ck, false)?;
        return Ok(true);
    }
    let r = b.ckpt.resume.take().expect("resuming");
    let stage_end = r.latest.run.stage_end;
    apply_checkpoint(b, idx, r.latest, true)?;
    Ok(stage_end)
}

/// Restores `ck` into scene `idx`, its observers and its output (see [`at_run_until`]);
/// `last`: the final checkpoint, after which its `history.csv` is rewritten.
fn apply_checkpoint(b: &mut Shared, idx: usize, ck: Checkpoint, last: bool) -> crate::Result<()> {
    let changed = |what: &str| {
        Err(crate::Error::Scene(format!(
            "--resume: {what} differ from the checkpoint's: the run cannot be continued"
        )))
    };
    if ck.run.script_hash != crate::io::run_info::script_hash(b.script_text.as_bytes()) {
        return changed("the script's contents");
    }
    if ck.run.parameters != b.params.resolved {
        return changed("the script's parameters");
    }
    if ck.run.scene != idx {
        return changed("the scenes of the script");
    }
    let st = &mut b.scenes[idx];
    let same_every = ck.run.every.len() == st.every.len()
        && ck
            .run
            .every
            .iter()
            .zip(&st.every)
            .all(|((iv, _), e)| iv.to_bits() == e.schedule.interval.to_bits());
    if !same_every {
        return changed("the `every` observers");
    }
    let Some(out) = st.output.as_mut() else {
        return changed("the scene and output");
    };
    checkpoint::restore(&mut st.scene, ck.scene)?;
    for ((_, next), e) in ck.run.every.iter().zip(st.every.iter_mut()) {
        e.schedule.next = *next;
    }
    if let Some((iv, next)) = ck.run.checkpoint_every {
        b.ckpt.every = Some(iv);
        b.ckpt.next = next;
    }
    st.write_contacts = ck.run.write_contacts;
    out.write_contacts = ck.run.write_contacts;
    let empty = History::new(out.dir().join("history.csv"));
    let full = st.on_disk.as_ref().unwrap_or(&empty);
    out.set_history(checkpoint::history_prefix(full, ck.run.history_rows)?);
    out.set_wall_seconds(ck.run.wall_s);
    if last {
        out.hold_flush = false;
        if out.history().is_empty() && !full.is_empty() {
            // The rows on disk all came after the checkpoint.
            let p = out.dir().join("history.csv");
            std::fs::remove_file(&p).map_err(|e| crate::Error::io(&p, e))?;
        }
        out.flush()?;
    }
    Ok(())
}
