//! mpmcd command line: runs an experiment script.
//!
//! Exit status: 0 done; 1 the run failed (what was written stays valid); 2 bad usage or
//! script error; 130 interrupted by Ctrl-C.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};

use mpmcd::checkpoint::{self, ResumePlan};
use mpmcd::script::{self, Limits, Outcome, Progress, RunOptions, ScriptError};

/// Examples and exit codes, after the options in `--help`.
const AFTER_HELP: &str = "\
Examples:
  mpmcd scripts/compaction.rhai
      Run the script with its defaults; output in out/compaction/.
  mpmcd scripts/compaction.rhai --set count=30 --set cells=4 -o out/quick
      Override parameters (typed like their defaults), choose the output directory.
  mpmcd scripts/compaction.rhai --params
      List the script's parameters with their types, defaults and comments.
  mpmcd scripts/compaction.rhai --plan
      Print the stages a step will run and the size of the problem, without stepping.
  mpmcd --resume out/compaction
      Continue an interrupted or failed run from its last checkpoint.
  RAYON_NUM_THREADS=4 mpmcd scripts/single_disc.rhai -q
      Four worker threads (-j 4 does the same), no progress display.

Exit status:
  0    done
  1    the run failed (e.g. a step did not converge, the disk is full); what was
       written stays valid
  2    bad usage or script error (reported as file:line:column: message)
  130  interrupted (Ctrl-C); continue with --resume DIR

Scripting API, units and defaults: docs/scripting.md.";

/// Implicit MPM with Contact Dynamics for soft particles: runs an experiment script.
#[derive(Parser, Debug)]
#[command(name = "mpmcd", version, about, after_help = AFTER_HELP)]
struct Cli {
    /// The experiment script (Rhai), e.g. scripts/compaction.rhai.
    #[arg(required_unless_present = "resume")]
    script: Option<PathBuf>,
    /// Continue the interrupted run in DIR from its last checkpoint (same script, same
    /// parameters; history.csv and the VTK series are continued).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["script", "sets", "out", "force", "plan", "params"])]
    resume: Option<PathBuf>,
    /// Override a script parameter: --set NAME=VALUE (typed like the script's default).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Output directory (default: out/<script stem>/).
    #[arg(short = 'o', long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Worker threads (default: $RAYON_NUM_THREADS when set, else on --resume the run's
    /// own, else all cores).
    #[arg(short = 'j', long, value_name = "N")]
    threads: Option<usize>,
    /// No progress bar (on a terminal) or status lines (otherwise).
    #[arg(short = 'q', long)]
    quiet: bool,
    /// Overwrite a non-empty output directory.
    #[arg(long)]
    force: bool,
    /// Print the effects plan and the work estimate, without stepping.
    #[arg(long)]
    plan: bool,
    /// List the script's parameters (name, type, default, the comment on their line),
    /// without running the script or writing anything.
    #[arg(long, conflicts_with_all = ["sets", "out", "force", "plan"])]
    params: bool,
    /// Sandbox: maximum number of script operations between two engine steps (the count
    /// restarts at each step and when run_until returns; 0: no limit).
    #[arg(long, value_name = "N", default_value_t = Limits::default().max_operations)]
    max_operations: u64,
    /// Sandbox: maximum depth of nested function calls in the script.
    #[arg(long, value_name = "N", default_value_t = Limits::default().max_call_levels)]
    max_call_levels: usize,
    /// Sandbox: maximum length of a script string (bytes; 0: no limit).
    #[arg(long, value_name = "N", default_value_t = Limits::default().max_string_size)]
    max_string_size: usize,
    /// Sandbox: maximum number of elements of a script array (0: no limit).
    #[arg(long, value_name = "N", default_value_t = Limits::default().max_array_size)]
    max_array_size: usize,
}

/// The environment variable that sets the number of worker threads when `--threads`
/// is not given (rayon's own name for it).
const THREADS_ENV: &str = "RAYON_NUM_THREADS";

/// Worker threads: `--threads`, else `RAYON_NUM_THREADS` (a positive integer; empty
/// counts as unset), else the resumed run's, else all cores. A `RAYON_NUM_THREADS` that
/// is not a positive integer is a usage error naming it (ignored when `--threads` is
/// given).
fn worker_threads(cli: Option<usize>, resumed: Option<usize>) -> Result<usize, ScriptError> {
    if let Some(n) = cli {
        if n == 0 {
            return Err(ScriptError::Usage("--threads must be at least 1".into()));
        }
        return Ok(n);
    }
    match std::env::var(THREADS_ENV) {
        Ok(v) if v.trim().is_empty() => {}
        Ok(v) => {
            return match v.trim().parse::<usize>() {
                Ok(n) if n > 0 => Ok(n),
                _ => Err(ScriptError::Usage(format!(
                    "{THREADS_ENV}={v:?}: expected a positive integer (the number of worker \
                     threads); set it to one, unset it, or give --threads N"
                ))),
            };
        }
        Err(std::env::VarError::NotPresent) => {}
        Err(std::env::VarError::NotUnicode(v)) => {
            return Err(ScriptError::Usage(format!(
                "{THREADS_ENV}={v:?}: expected a positive integer (the number of worker threads)"
            )));
        }
    }
    Ok(resumed.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    }))
}

fn main() {
    // A panic is a bug in mpmcd: say so, and where; the run then ends with status 1.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("mpmcd: internal error (please report it): {info}");
    }));
    let code = match run() {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {}", e.message());
            e.exit_code()
        }
    };
    std::process::exit(code);
}

/// Seconds between two status lines when stderr is not a terminal.
const STATUS_EVERY_SECONDS: f64 = 5.0;

/// The plain progress report for logs: one line on stderr at the first step of each
/// scene, then at most one every `every_s` seconds of wall time:
/// `progress: [scene: ]step N, t = T s[, P%][, ETA M s][, R steps/s][, message]`.
/// The rate is over the scene's steps so far; the ETA extrapolates the script's
/// progress fraction linearly in wall time.
struct StatusLine {
    every_s: f64,
    last: Option<Instant>,
    scene: Option<Option<String>>,
    scene_start: (Instant, u64),
}

impl StatusLine {
    fn new(every_s: f64) -> StatusLine {
        StatusLine {
            every_s,
            last: None,
            scene: None,
            scene_start: (Instant::now(), 0),
        }
    }

    fn update(&mut self, p: &Progress) {
        use std::io::Write;
        let now = Instant::now();
        if self.scene.as_ref() != Some(&p.scene) {
            self.scene = Some(p.scene.clone());
            self.scene_start = (now, p.step.saturating_sub(1));
            self.last = None;
        }
        if matches!(self.last, Some(t) if now.duration_since(t).as_secs_f64() < self.every_s) {
            return;
        }
        self.last = Some(now);
        let elapsed = now.duration_since(self.scene_start.0).as_secs_f64();
        let mut line = String::from("progress: ");
        if let Some(s) = &p.scene {
            line += &format!("{s}: ");
        }
        line += &format!("step {}, t = {:.4e} s", p.step, p.time);
        if let Some(f) = p.fraction.map(|f| f.clamp(0.0, 1.0)) {
            line += &format!(", {:.0}%", 100.0 * f);
            if f > 0.0 && elapsed > 0.0 {
                line += &format!(", ETA {:.0} s", elapsed * (1.0 - f) / f);
            }
        }
        let steps = p.step.saturating_sub(self.scene_start.1);
        if elapsed > 0.0 && steps > 1 {
            line += &format!(", {:.2} steps/s", steps as f64 / elapsed);
        }
        if !p.message.is_empty() {
            line += &format!(", {}", p.message);
        }
        let _ = writeln!(std::io::stderr(), "{line}");
    }
}

/// `--resume DIR`: continue with the run's own copy `DIR/script.rhai` when it is the
/// script the checkpoint was written with (so an edited or moved source file does not
/// matter), else with the original script as `checkpoint::plan_resume` finds it (which
/// also explains every refusal).
fn plan_resume(dir: &Path) -> Result<ResumePlan, ScriptError> {
    let from_copy = || -> Option<ResumePlan> {
        let info = mpmcd::io::RunInfo::read(dir).ok()?;
        if info.status == mpmcd::io::RunStatus::Finished {
            return None;
        }
        let ck = checkpoint::read(&checkpoint::latest_path(dir)).ok()?;
        let copy = dir.join(script::SCRIPT_COPY);
        let bytes = std::fs::read(&copy).ok()?;
        (mpmcd::io::run_info::script_hash(&bytes) == ck.run.script_hash).then(|| ResumePlan {
            script: copy,
            sets: ck.run.parameters.clone(),
            threads: ck.run.threads,
            time: ck.scene.time,
            step: ck.scene.step_count,
        })
    };
    match from_copy() {
        Some(plan) => Ok(plan),
        None => checkpoint::plan_resume(dir).map_err(|e| ScriptError::Usage(e.to_string())),
    }
}

fn run() -> Result<(), ScriptError> {
    let cli = parse_cli()?;
    let mut sets = parse_sets(&cli.sets)?;
    let limits = Limits {
        max_operations: cli.max_operations,
        max_call_levels: cli.max_call_levels,
        max_string_size: cli.max_string_size,
        max_array_size: cli.max_array_size,
    };
    if cli.params {
        // `--params`: the script's parameters, without running it (nothing is written).
        let script = cli.script.clone().expect("clap requires a script");
        let list = script::list_params(&script, &limits)?;
        print!("{}", list.render());
        if let Some(why) = &list.stopped {
            eprintln!("note: computed defaults are missing: the script stopped before its first scene: {why}");
        }
        return Ok(());
    }
    // `--resume DIR`: the run's own script and parameters, checked against its checkpoint.
    let resume = match &cli.resume {
        Some(dir) => Some(plan_resume(dir)?),
        None => None,
    };
    let threads = worker_threads(cli.threads, resume.as_ref().map(|r| r.threads))?;
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .map_err(|e| ScriptError::Usage(format!("--threads {threads}: {e}")))?;
    let (script, out) = match (&resume, &cli.resume) {
        (Some(r), Some(dir)) => {
            sets = r.sets.clone();
            if !cli.quiet {
                println!(
                    "resuming {} from t = {:e} s, step {}",
                    dir.display(),
                    r.time,
                    r.step
                );
            }
            (r.script.clone(), Some(dir.clone()))
        }
        _ => (
            cli.script.clone().expect("clap requires a script"),
            cli.out.clone(),
        ),
    };
    let opts = RunOptions {
        script,
        sets,
        out,
        force: cli.force,
        plan_only: cli.plan,
        limits,
        threads,
    };
    let interrupt = interrupt_on_ctrlc();
    let (bar, sink) = progress_display(&cli);
    let result = if resume.is_some() {
        script::resume(opts, sink, interrupt)
    } else {
        script::run(opts, sink, interrupt)
    };
    bar.finish_and_clear();
    let outcome = result?;
    if !cli.quiet {
        print_outcome(outcome);
    }
    Ok(())
}

/// The command line; `--help` and `--version` print and exit with status 0, any other
/// error is a usage error (exit status 2) with clap's message.
fn parse_cli() -> Result<Cli, ScriptError> {
    Cli::try_parse().map_err(|e| {
        if matches!(
            e.kind(),
            clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion
        ) {
            print!("{e}");
            std::process::exit(0);
        }
        let text = e.to_string();
        let text = text.trim_end();
        ScriptError::Usage(text.strip_prefix("error: ").unwrap_or(text).to_string())
    })
}

/// The `--set NAME=VALUE` pairs as (name, value), the name trimmed.
fn parse_sets(sets: &[String]) -> Result<Vec<(String, String)>, ScriptError> {
    let mut out = Vec::new();
    for s in sets {
        let Some((k, v)) = s.split_once('=') else {
            return Err(ScriptError::Usage(format!(
                "--set {s}: expected NAME=VALUE"
            )));
        };
        out.push((k.trim().to_string(), v.to_string()));
    }
    Ok(out)
}

/// The flag that Ctrl-C sets (the run stops at the end of the step); a second Ctrl-C
/// while the first is being handled ends the process at once (exit status 130).
fn interrupt_on_ctrlc() -> Arc<AtomicBool> {
    let interrupt = Arc::new(AtomicBool::new(false));
    let flag = interrupt.clone();
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
    });
    interrupt
}

/// How the run's progress is shown: on a terminal a progress bar (returned, to be
/// cleared at the end; script `print`/`debug` lines are written with it cleared);
/// otherwise (Slurm, nohup, CI logs) a plain status line every few seconds; nothing with
/// `--quiet` or `--plan`. Returns the bar and the sink that the run reports to.
fn progress_display(cli: &Cli) -> (ProgressBar, Box<dyn FnMut(&Progress)>) {
    let batch = !cli.quiet && !cli.plan && !std::io::stderr().is_terminal();
    let bar = if cli.quiet || cli.plan || batch {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:30} {percent:>3}% ETA {eta} {msg}",
            )
            .expect("valid template"),
        );
        b
    };
    {
        let b = bar.clone();
        script::set_line_guard(move |write| b.suspend(write));
    }
    let bar2 = bar.clone();
    let mut status = StatusLine::new(STATUS_EVERY_SECONDS);
    let sink = Box::new(move |p: &Progress| {
        if batch {
            status.update(p);
            return;
        }
        if let Some(f) = p.fraction {
            bar2.set_position((f.clamp(0.0, 1.0) * 1000.0) as u64);
        }
        bar2.set_message(format!(
            "{}t = {:.4e} s, step {}{}{}",
            p.scene
                .as_ref()
                .map(|s| format!("{s}: "))
                .unwrap_or_default(),
            p.time,
            p.step,
            if p.message.is_empty() { "" } else { ", " },
            p.message
        ));
    });
    (bar, sink)
}

/// The summary of a finished run: the share of each stage in the time, the retried step
/// attempts by cause, the steps and the output directory.
fn print_outcome(outcome: Outcome) {
    match outcome {
        Outcome::Finished {
            steps,
            out_dir,
            stages,
            retries,
        } => {
            let total: f64 = stages.iter().map(|(_, t)| t).sum();
            if total > 0.0 {
                let parts: Vec<String> = stages
                    .iter()
                    .map(|(n, t)| format!("{n} {:.0}%", 100.0 * t / total))
                    .collect();
                println!("time per stage: {}", parts.join(", "));
            }
            if !retries.is_empty() {
                let n: u64 = retries.iter().map(|(_, n)| n).sum();
                let parts: Vec<String> = retries.iter().map(|(c, n)| format!("{c} {n}")).collect();
                println!(
                    "step attempts retried with a smaller dt: {n} ({})",
                    parts.join(", ")
                );
            }
            match out_dir {
                Some(d) => println!("done: {steps} steps, output in {}", d.display()),
                None => println!("done: {steps} steps"),
            }
        }
        Outcome::Planned => {}
    }
}
