//! The adaptive stepping itself (retry with half the step, growth, clear failure with the
//! last good state kept, non-finite values named) and the scene check.

use mpmcd::math::Vec2;
use mpmcd::{Error, Scene, SolverSettings};

use super::{assert_finite, elastic, settings, squeezed_disc, von_mises, DIAMETER, YOUNG};

/// A step that Newton cannot finish at dt is retried with dt/2 until it can, recorded in
/// the report, and dt grows back ×1.5 after `dt_grow_after` easy steps, never above dt.
#[test]
fn failed_step_is_retried_with_half_the_step_and_grows_back() {
    // The plasticity test's large step: h = 3 ms on a yielding disc makes plain Newton
    // cycle (tests/engine/plasticity.rs), a few halvings make it converge. Without the ghost
    // penalty: with it (the default) Newton finishes that step in 8 iterations, so there is
    // nothing to retry.
    let settings = SolverSettings {
        ghost_penalty: 0.0,
        ..settings(2e-5)
    };
    let (mut s, top) = squeezed_disc(von_mises(0.45, 0.4e6, 0.0), 12.0, settings, 0.5);
    while s.walls[top].travel < 0.06 * DIAMETER {
        s.step().unwrap();
    }
    s.settings.dt = 3e-3;
    s.settings.newton_max_iterations = 8;
    s.settings.dt_grow_after = 2;
    let r = s.step().unwrap();
    println!(
        "h = 3 ms: accepted dt = {:e} s after {} retries",
        r.dt, r.retries
    );
    assert!(r.retries >= 1, "no retry");
    // The retries are counted by cause for the run's summary: Newton, since it is the one
    // capped here (NLGS may add its own if a halved step ends unconverged).
    let newton = s
        .step_size
        .retry_causes
        .iter()
        .find(|(c, _)| c == "Newton not converged")
        .map_or(0, |(_, n)| *n);
    assert!(newton >= 1, "{:?}", s.step_size.retry_causes);
    assert_eq!(
        s.step_size.retry_causes.iter().map(|(_, n)| n).sum::<u64>(),
        s.step_size.retries_total,
        "{:?}",
        s.step_size.retry_causes
    );
    // Each retry halves: dt = 3 ms / 2^retries exactly.
    assert_eq!(r.dt, 3e-3 / 2f64.powi(r.retries as i32));
    assert_eq!(s.step_size.current_dt, r.dt);
    // Two easy steps later the step grows by 1.5 (if they are easy at the reduced size).
    let mut easy = true;
    for _ in 0..2 {
        easy &= s.step().unwrap().retries == 0;
    }
    if easy {
        assert!(
            s.step_size.current_dt > r.dt && s.step_size.current_dt <= 1.5 * r.dt * (1.0 + 1e-12)
        );
    }
    assert!(s.step_size.current_dt <= s.settings.dt);
    assert_finite(&s, "retried");
}

/// A step that cannot succeed at any size (Newton with one iteration and tolerance 1e-14)
/// stops with StepFailed naming step, time, dt and the Newton failure, after the halvings
/// to dt_min, and the scene is left exactly at the state before the step.
#[test]
fn unrecoverable_step_fails_clearly_and_keeps_the_last_good_state() {
    let st = SolverSettings {
        newton_max_iterations: 1,
        newton_tolerance: 1e-14,
        dt_min: Some(1e-4 / 8.0),
        ..settings(1e-4)
    };
    let (mut s, top) = squeezed_disc(von_mises(0.3, 1e3, 0.0), 10.0, st, 5.0);
    // Loaded from the first attempt on: a constant 50 m/s instead of the ramp, which
    // closes the 0.05-cell gap (0.3 mm) even in a step of dt_min (0.6 mm).
    s.walls[top].motion = None;
    s.walls[top].velocity = Vec2::new(0.0, -50.0);
    let x0 = s.bodies[0].points.position.clone();
    let (t0, n0) = (s.time, s.step_count);
    let e = s.step().unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    match &e {
        Error::StepFailed {
            step,
            dt,
            retries,
            reason,
            ..
        } => {
            assert_eq!(*step, 0);
            // 1e-4 → 5e-5 → 2.5e-5 → 1.25e-5 = dt_min: three retries.
            assert_eq!(*retries, 3);
            assert_eq!(*dt, 1e-4 / 8.0);
            assert!(matches!(**reason, Error::NotConverged { .. }), "{reason}");
        }
        other => panic!("expected StepFailed, got {other}"),
    }
    assert!(
        msg.contains("step 0") && msg.contains("dt = ") && msg.contains("Newton"),
        "{msg}"
    );
    assert_eq!(s.time, t0);
    assert_eq!(s.step_count, n0);
    assert_eq!(
        s.bodies[0].points.position, x0,
        "state before the step restored"
    );
}

/// A non-finite value is caught at the stage where it appears, with body and point named.
#[test]
fn non_finite_value_names_stage_body_and_point() {
    let st = SolverSettings {
        dt_min: Some(1e-5),
        ..settings(1e-5)
    };
    let mut s = Scene::new(0.005, st).unwrap();
    let m = s.add_material(elastic(YOUNG, 0.45));
    s.add_disc(Vec2::zeros(), 0.02, m, Vec2::zeros()).unwrap();
    s.add_disc(Vec2::new(0.1, 0.0), 0.02, m, Vec2::zeros())
        .unwrap();
    s.bodies[1].points.state[7].stress.xx = f64::NAN;
    let e = s.step().unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    let Error::StepFailed { reason, .. } = &e else {
        panic!("expected StepFailed, got {msg}");
    };
    match &**reason {
        Error::NonFinite { stage, body, .. } => {
            // The NaN stress enters the internal force at particle-to-grid; the nodal
            // velocities stay finite there, so the first guard that sees it is the
            // material stage's residual, or the free velocity solved from it.
            assert_eq!(*body, 1);
            assert!(
                ["material", "free_velocity", "particle_to_grid"].contains(&stage.as_str()),
                "{stage}"
            );
        }
        other => panic!("expected NonFinite, got {other}"),
    }
    assert!(msg.contains("body 1"), "{msg}");
}

/// The scene check warns about a fast wall against a fine grid, and is silent for the
/// paper's single disc at its usual settings.
#[test]
fn scene_check_warns_about_fast_motion_only_when_it_matters() {
    let (s, _) = squeezed_disc(elastic(YOUNG, 0.45), 12.0, settings(1e-5), 0.5);
    assert!(s.check().is_empty(), "{:?}", s.check());
    let (mut s, top) = squeezed_disc(elastic(YOUNG, 0.45), 12.0, settings(1e-3), 0.5);
    // 20 m/s × 1 ms = 20 mm = 4 cells of 5 mm.
    s.walls[top].velocity = Vec2::new(0.0, -20.0);
    let w = s.check();
    assert!(w.iter().any(|m| m.contains("4.00 cells")), "{w:?}");
    // A warning is one sentence: no run of spaces from a lost line continuation.
    assert!(w.iter().all(|m| !m.contains("  ")), "{w:?}");
}

/// The step guard retries a step in which a body's boundary moved more than a cell, not
/// one in which a disc only spun about its centre (its points move along its own outline,
/// which changes no contact gap; the frictionless discs of a slow compaction spin like
/// this at long steps). A free elastic disc of 12 cells across, 2 cells above a wall (so
/// the guard is on), at dt = 10 ms (about 400× the explicit limit), given a rigid spin
/// whose rim moves 1.5 cells a step: no retry in 8 steps. The same disc translating
/// parallel to the wall at the same rim speed moves its boundary 1.5 cells a step and
/// must be retried. (With the guard on points alone both are retried.)
#[test]
fn a_spinning_disc_is_not_retried_but_a_sliding_one_is() {
    let cells = 12.0;
    let cell = DIAMETER / cells;
    let (radius, dt) = (DIAMETER / 2.0, 1e-2);
    let rim_speed = 1.5 * cell / dt;
    let run = |spin: bool| {
        let mut s = Scene::new(cell, settings(dt)).unwrap();
        let m = s.add_material(elastic(YOUNG, 0.3));
        let center = Vec2::new(0.0, radius + 2.0 * cell);
        let v = if spin {
            Vec2::zeros()
        } else {
            Vec2::new(rim_speed, 0.0)
        };
        s.add_disc(center, radius, m, v).unwrap();
        s.add_wall(Vec2::zeros(), Vec2::new(0.0, 1.0), 0.0).unwrap();
        if spin {
            // ω = rim speed / R (25 rad/s): the centrifugal stress ρω²R² = 0.56 kPa,
            // 6·10⁻⁵ E, leaves the outline in place to far below a cell.
            let omega = rim_speed / radius;
            let b = &mut s.bodies[0];
            for (v, x) in b.points.velocity.iter_mut().zip(&b.points.position) {
                let r = x - center;
                *v = omega * Vec2::new(-r.y, r.x);
            }
        }
        assert!(s.plan().walls);
        let mut retries = 0;
        for _ in 0..8 {
            retries += s.step().unwrap().retries;
        }
        assert_finite(&s, if spin { "spinning" } else { "sliding" });
        retries
    };
    assert_eq!(run(true), 0, "the spinning disc was retried");
    assert!(run(false) > 0, "the sliding disc was not retried");
}
