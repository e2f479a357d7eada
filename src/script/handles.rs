//! The handles a script holds (scene, material, wall, body) and the access to the shared
//! run state through them: a scene read or changed, refused while a step runs ([`BUSY`])
//! or once the scene has finished ([`closed`]), and its output directory, created on
//! first use ([`with_output`]).

use super::maps::*;
use super::plan::print_plan;
use super::resume::open_output;
use super::state::{output_result, ScriptScene, Shared, SharedRef};
use super::terminate;
use crate::material::Material;
use crate::output::Output;
use crate::scene::Scene;

/// Token that ends the script after `--plan` printed the plan.
pub const PLAN_DONE: &str = "mpmcd-plan-done";

/// A material built by `elastic(…)` or `von_mises(…)`.
#[derive(Clone)]
pub struct MaterialHandle(pub Material);

/// A scene of the script (`scene(…)`); also the `st` passed to observers.
#[derive(Clone)]
pub struct SceneHandle {
    pub(super) sh: SharedRef,
    /// Index in `Shared::scenes`.
    pub(super) idx: usize,
}

/// A wall of a scene.
#[derive(Clone)]
pub struct WallHandle {
    pub(super) sh: SharedRef,
    pub(super) scene: usize,
    pub(super) id: usize,
}

/// A body of a scene.
#[derive(Clone)]
pub struct BodyHandle {
    pub(super) sh: SharedRef,
    pub(super) scene: usize,
    pub(super) id: usize,
}

pub(super) const BUSY: &str = "the scene is busy (called from inside a step)";

pub(super) fn with_scene<T>(sh: &SharedRef, idx: usize, f: impl FnOnce(&Scene) -> T) -> RResult<T> {
    let b = sh.try_borrow().or_else(|_| err(BUSY))?;
    Ok(f(&b.scenes[idx].scene))
}

/// Why a finished scene cannot do `what`.
pub(super) fn closed<T>(st: &ScriptScene, what: &str) -> RResult<T> {
    err(format!(
        "{} has finished (a later scene(#{{ … }}) was started), so it cannot {what}; its \
         results can still be read (s.history(…), properties)",
        st.label()
    ))
}

pub(super) fn with_scene_mut<T>(
    sh: &SharedRef,
    idx: usize,
    f: impl FnOnce(&mut Scene) -> RResult<T>,
) -> RResult<T> {
    let mut b = sh.try_borrow_mut().or_else(|_| err(BUSY))?;
    let st = &mut b.scenes[idx];
    if st.closed {
        return closed(st, "be changed");
    }
    f(&mut st.scene)
}

/// The open scene `idx` for a change of its observers or closures.
pub(super) fn with_state_mut<T>(
    sh: &SharedRef,
    idx: usize,
    what: &str,
    f: impl FnOnce(&mut ScriptScene) -> T,
) -> RResult<T> {
    let mut b = sh.try_borrow_mut().or_else(|_| err(BUSY))?;
    let st = &mut b.scenes[idx];
    if st.closed {
        return closed(st, what);
    }
    Ok(f(st))
}

/// The scene's output directory, created on first use (the run's directory for an
/// unnamed scene, `<out>/<name>/` for a named one).
pub(super) fn with_output<T>(
    sh: &SharedRef,
    idx: usize,
    f: impl FnOnce(&mut Output, &Scene) -> crate::Result<T>,
) -> RResult<T> {
    let mut b = sh.try_borrow_mut().or_else(|_| err(BUSY))?;
    let b = &mut *b;
    if b.opts.plan_only {
        // `--plan`: the scene as built when the first output is asked for is the plan.
        print_plan(&b.scenes[idx], None);
        return terminate(PLAN_DONE);
    }
    if b.scenes[idx].closed {
        return closed(&b.scenes[idx], "write output");
    }
    if b.scenes[idx].output.is_none() {
        // A directory that cannot be used (not empty, not a directory, not allowed) is
        // the command line's or the script's error; a full disk fails the run.
        let prepared = b.prepare_root();
        full_disk_fails_run(b, prepared)?;
        // In the scene's folder; on `--resume`, the interrupted run's, reopened.
        let opened = open_output(b, idx);
        let mut out = full_disk_fails_run(b, opened)?;
        out.write_contacts = b.scenes[idx].write_contacts;
        engine_result(out.set_vtk_precision(b.scenes[idx].vtk_precision))?;
        b.scenes[idx].output = Some(out);
    }
    let st = &mut b.scenes[idx];
    let written = f(st.output.as_mut().expect("created"), &st.scene);
    output_result(b, written)
}

/// [`output_result`] for a full disk or quota, [`engine_result`] for any other
/// error (a script error).
pub(super) fn full_disk_fails_run<T>(b: &mut Shared, r: crate::Result<T>) -> RResult<T> {
    match r {
        Err(e) if e.is_storage_full() => output_result(b, Err(e)),
        other => engine_result(other),
    }
}
