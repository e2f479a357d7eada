//! Checkpoints of a script's run and `mpmcd --resume`: the scenes' outputs reopened from
//! the interrupted run ([`open_output`]), checkpoints written between steps
//! ([`write_checkpoint`], [`maybe_checkpoint`]), and at each `run_until` call of a
//! resumed run the checkpointed state put back into its scene ([`at_run_until`]).

use super::state::{Shared, SharedRef};
use crate::checkpoint::{self, Checkpoint, RunState};
use crate::io::history::History;
use crate::output::Output;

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
