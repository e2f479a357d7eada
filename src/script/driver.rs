//! `s.run_until(|st| …)`: the script's scenes run through the engine's run loop
//! ([`crate::run::drive`]), with the script's observers, closures, checkpoints and
//! Ctrl-C handling as the loop's hooks.

use std::sync::atomic::Ordering;

use rhai::{Dynamic, FnPtr, Map, NativeCallContext};

use super::errors::in_callback;
use super::handles::{
    closed, with_output, with_scene, with_scene_mut, SceneHandle, BUSY, PLAN_DONE,
};
use super::maps::*;
use super::plan::{plan_details, print_plan};
use super::resume;
use super::{Progress, ScriptError, SharedRef};
use crate::run::{drive, save_last_good_state, Experiment};

/// Records in run.ron that scene `idx` runs, with its plan.
fn note_run(sh: &SharedRef, idx: usize) -> RResult<()> {
    use crate::io::run_info::{PlanInfo, RunInfo, SceneInfo};
    let mut b = sh.borrow_mut();
    let b = &mut *b;
    let st = &mut b.scenes[idx];
    st.ran = true;
    let entry = SceneInfo {
        number: st.number,
        name: st.name.clone(),
        dir: st.name.clone().map(Into::into).unwrap_or_default(),
        plan: PlanInfo {
            stages: st
                .scene
                .plan()
                .stages()
                .iter()
                .map(|s| s.name().to_string())
                .collect(),
            details: plan_details(&st.scene),
        },
        steps: st.scene.step_count,
    };
    let info = b.run_info.get_or_insert_with(|| {
        let mut i = RunInfo::new(&b.opts.script, b.script_text.as_bytes());
        i.threads = b.opts.threads;
        i
    });
    info.parameters = b.params.resolved.clone();
    // The top-level plan is the first scene's (the only one for a one-scene script).
    if info.scenes.first().is_none_or(|e| e.number == entry.number) {
        info.plan = entry.plan.clone();
    }
    match info.scenes.iter_mut().find(|e| e.number == entry.number) {
        Some(e) => *e = entry,
        None => info.scenes.push(entry),
    }
    let written = info.write(&b.out_dir);
    super::output_result(b, written)
}

/// `run_until(pred)` of scene `h`: refuses a nested run, prepares the output and
/// run.ron, applies a `--resume` checkpoint, then runs the loop.
pub(super) fn run_until(ctx: NativeCallContext, h: &mut SceneHandle, pred: FnPtr) -> RResult<()> {
    let sh = h.sh.clone();
    let idx = h.idx;
    let plan_only = sh.borrow().opts.plan_only;
    if plan_only {
        print_plan(&sh.try_borrow().or_else(|_| err(BUSY))?.scenes[idx], None);
        return super::terminate(PLAN_DONE);
    }
    // One run at a time: a run_until from inside an observer or closure is refused.
    {
        let mut b = sh.try_borrow_mut().or_else(|_| err(BUSY))?;
        if b.running {
            return err(
                "run_until cannot be called while the scene runs (from an observer, a \
                 wall velocity or a run_until closure); call it at the top level of the script",
            );
        }
        if b.scenes[idx].closed {
            return closed(&b.scenes[idx], "run (run_until)");
        }
        b.running = true;
        b.defer_interrupt.store(true, Ordering::SeqCst);
    }
    // When run_until returns to the script (done or failed), the script's code after
    // it gets a fresh operation count.
    struct Running(SharedRef);
    impl Drop for Running {
        fn drop(&mut self) {
            if let Ok(mut b) = self.0.try_borrow_mut() {
                b.running = false;
                b.defer_interrupt.store(false, Ordering::SeqCst);
                b.engine_advanced();
            }
        }
    }
    let _running = Running(sh.clone());
    // Output directory and run.ron (status running) before the first step.
    with_output(&sh, idx, |_, _| Ok(()))?;
    note_run(&sh, idx)?;
    {
        // The scene check's warnings (also in run.ron's plan details).
        let b = sh.borrow();
        for w in b.scenes[idx].scene.check() {
            eprintln!("warning: {w}");
        }
    }
    // `--resume`: the checkpointed state replaces the scene (or this stage is over).
    if engine_result(resume::at_run_until(&sh, idx))? {
        return Ok(());
    }
    // The progress bar names the scene when there are several or it has a name.
    let label = {
        let b = sh.borrow();
        let st = &b.scenes[idx];
        (st.name.is_some() || st.number > 1).then(|| st.label())
    };
    let mut run = ScriptRun {
        ctx: &ctx,
        h,
        pred: &pred,
        sh,
        idx,
        label,
    };
    drive(&mut run)
}

/// The hooks of one `run_until` call.
struct ScriptRun<'a, 'c> {
    ctx: &'a NativeCallContext<'c>,
    h: &'a mut SceneHandle,
    pred: &'a FnPtr,
    sh: SharedRef,
    idx: usize,
    label: Option<String>,
}

impl ScriptRun<'_, '_> {
    /// Calls a script closure with the scene handle; `what` names it in an error.
    fn call(&self, f: &FnPtr, what: &str) -> RResult<Dynamic> {
        f.call_within_context::<Dynamic>(self.ctx, (self.h.clone(),))
            .map_err(|e| self.in_closure(e, f, what))
    }

    /// An error from the closure `f` (see [`in_callback`]).
    fn in_closure(
        &self,
        e: Box<rhai::EvalAltResult>,
        f: &FnPtr,
        what: &str,
    ) -> Box<rhai::EvalAltResult> {
        let closure = self
            .sh
            .try_borrow()
            .ok()
            .and_then(|b| b.closures.get(f.fn_name()).copied());
        in_callback(e, what, self.ctx.call_position(), closure)
    }
}

impl Experiment for ScriptRun<'_, '_> {
    type Error = Box<rhai::EvalAltResult>;

    fn observe(&mut self) -> RResult<()> {
        let due: Vec<FnPtr> = {
            let mut b = self.sh.borrow_mut();
            let st = &mut b.scenes[self.idx];
            // The step about to be taken (adaptive stepping may have reduced it).
            let (t, dt) = (st.scene.time, st.scene.step_size.current_dt);
            st.every
                .iter_mut()
                .filter_map(|e| e.schedule.due(t, dt).then(|| e.f.clone()))
                .collect()
        };
        for f in due {
            let _ = self.call(&f, "in an `every` observer")?;
        }
        Ok(())
    }

    fn done(&mut self) -> RResult<bool> {
        let done = self.call(self.pred, "in the run_until closure")?;
        done.clone().try_cast::<bool>().map_or_else(
            || {
                err(format!(
                    "run_until's closure must return true or false, got {}",
                    type_of(&done)
                ))
            },
            Ok,
        )
    }

    fn check_interrupt(&mut self) -> RResult<()> {
        let (sh, idx) = (&self.sh, self.idx);
        if !sh.borrow().interrupt.load(Ordering::SeqCst) {
            return Ok(());
        }
        let step = with_scene(sh, idx, |s| s.step_count)?;
        let _ = with_output(sh, idx, |o, s| o.write_vtk(s));
        let dir = sh.borrow().out_dir.display().to_string();
        let saved = match resume::write_checkpoint(sh, idx, false) {
            Ok(()) => format!("; continue it with `mpmcd --resume {dir}`"),
            Err(e) => format!("; the checkpoint could not be written: {e}"),
        };
        sh.borrow_mut().failure = Some(ScriptError::Interrupted(format!(
            "stopped by the user (Ctrl-C) at step {step}{saved}"
        )));
        super::terminate(super::INTERRUPTED)
    }

    /// The checkpoint schedule, then the wall velocities from the script's closures
    /// (evaluated at the start of the step).
    fn before_step(&mut self) -> RResult<()> {
        let (sh, idx) = (&self.sh, self.idx);
        let written = resume::maybe_checkpoint(sh, idx);
        super::output_result(&mut sh.borrow_mut(), written)?;
        let motions: Vec<(usize, FnPtr)> = sh.borrow().scenes[idx].motions.clone();
        if motions.is_empty() {
            return Ok(());
        }
        let t = with_scene(sh, idx, |s| s.time)?;
        for (id, f) in motions {
            let what = format!("in the velocity closure of wall {id}");
            let v = f
                .call_within_context::<Dynamic>(self.ctx, (t,))
                .map_err(|e| self.in_closure(e, &f, &what))?;
            let v = as_vec2(&v, "velocity").map_err(|e| self.in_closure(e, &f, &what))?;
            with_scene_mut(sh, idx, |s| {
                s.walls[id].velocity = v;
                Ok(())
            })?;
        }
        Ok(())
    }

    fn step(&mut self) -> RResult<()> {
        let (sh, idx) = (&self.sh, self.idx);
        let stepped = {
            let mut b = sh.borrow_mut();
            b.scenes[idx].scene.step()
        };
        if let Err(e) = stepped {
            let _ = with_output(sh, idx, |o, s| {
                save_last_good_state(o, s);
                Ok(())
            });
            sh.borrow_mut().failure = Some(ScriptError::Run(e.to_string()));
            return err(e.to_string());
        }
        // The engine advanced: the sandbox's operation count restarts.
        sh.borrow().engine_advanced();
        Ok(())
    }

    fn after_step(&mut self) -> RResult<()> {
        let (sh, idx) = (&self.sh, self.idx);
        let progress = sh.borrow().scenes[idx].progress.clone();
        let mut pr = with_scene(sh, idx, |s| Progress {
            time: s.time,
            step: s.step_count,
            fraction: None,
            message: String::new(),
            scene: self.label.clone(),
        })?;
        if let Some(f) = progress {
            let v = self.call(&f, "in the progress closure")?;
            if let Some(m) = v.clone().try_cast::<Map>() {
                if let Some(x) = m.get("fraction") {
                    pr.fraction = Some(as_f64(x, "fraction")?);
                }
                if let Some(x) = m.get("message") {
                    pr.message = x.to_string();
                }
            } else {
                pr.fraction = Some(as_f64(&v, "progress")?);
            }
        }
        {
            let mut b = sh.borrow_mut();
            (b.sink)(&pr);
        }
        // history.csv every few seconds: a failure to write it fails the run.
        with_output(sh, idx, |o, _| o.maybe_flush())
    }

    fn finish(&mut self) -> RResult<()> {
        with_output(&self.sh, self.idx, |o, _| o.flush())?;
        let written = resume::write_checkpoint(&self.sh, self.idx, true);
        super::output_result(&mut self.sh.borrow_mut(), written)
    }
}
