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
mod resume;
mod state;

pub use params::{list_params, ParamInfo, ParamList};
use state::output_failure;
pub(crate) use state::{output_result, Every, Resume, ScriptScene, Shared, SharedRef};

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use rhai::{Engine, EvalAltResult, Position};

use crate::checkpoint;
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
    let limits = opts.limits;
    let plan_only = opts.plan_only;
    let shared = new_shared(&opts, text.clone(), resume, sink, interrupt);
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
    check_sets(&opts.sets, &params::declared(&tree))?;
    let result = run_catching_panics(&engine, &ast, &shared);
    let mut sh = shared.borrow_mut();
    match result {
        Ok(()) if plan_only => Ok(Outcome::Planned),
        Ok(()) => finished(&mut sh),
        Err(e) => failed(&mut sh, &e, fmt),
    }
}

/// The state a run of `opts` shares, with the script's text; on `--resume` (`resume`
/// given), the interrupted run's directory is reused as it is (no emptiness check).
fn new_shared(
    opts: &RunOptions,
    text: String,
    resume: Option<Resume>,
    sink: Box<dyn FnMut(&Progress)>,
    interrupt: Arc<AtomicBool>,
) -> SharedRef {
    let out_dir = opts
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(&opts.script));
    let shared: SharedRef = Rc::new(RefCell::new(Shared::new(
        opts.clone(),
        out_dir,
        text,
        sink,
        interrupt,
    )));
    {
        let mut b = shared.borrow_mut();
        b.ckpt.resuming = resume.is_some();
        b.root_ready = resume.is_some();
        b.ckpt.resume = resume;
    }
    shared
}

/// Refuses a `--set` name that the script does not declare, with the nearest declared
/// name as a hint and the list of the script's parameters.
fn check_sets(sets: &[(String, String)], declared: &[String]) -> Result<(), ScriptError> {
    for (k, _) in sets {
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
    Ok(())
}

/// Runs the compiled script. A panic is a bug in mpmcd, not in the script: it ends the
/// run as a failure (the panic hook has printed where), and what was written stays valid.
fn run_catching_panics(
    engine: &Engine,
    ast: &rhai::AST,
    shared: &SharedRef,
) -> Result<(), Box<EvalAltResult>> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| engine.run_ast(ast))) {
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
    }
}

/// The end of a script that ran to its end: a run failure it caught with try/catch still
/// fails the run, as does a `--resume` whose checkpoint was never reached or a failure to
/// write the last rows and run.ron's status.
fn finished(sh: &mut Shared) -> Result<Outcome, ScriptError> {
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

/// The end of a script stopped by error `e`: `--plan`'s own stop, Ctrl-C, a run failure
/// (exit status 1), or a script error, formatted by `fmt`. run.ron records the status.
fn failed(
    sh: &mut Shared,
    e: &EvalAltResult,
    fmt: impl Fn(&EvalAltResult) -> String,
) -> Result<Outcome, ScriptError> {
    if let EvalAltResult::ErrorTerminated(tok, _) = errors::innermost(e) {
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
    let msg = fmt(e);
    let _ = sh.finish(crate::io::run_info::RunStatus::Failed(msg.clone()));
    Err(ScriptError::Script(msg))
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
        for (cause, n) in &s.step_size.retry_causes {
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
