//! Guards at the stage boundaries of a step: a NaN or infinity, a point volume ≤ 0, or a
//! point that moved more than [`MAX_CELLS_PER_STEP`] cells, is an error that names the
//! step, stage, body and point or node; the step driver then retries the step with a
//! smaller dt.

use crate::body::Body;
use crate::contact::Contact;
use crate::error::{Error, Result};
use crate::math::Vec2;
use crate::mpm::BodySolver;
use crate::scene::counters::Stage;
use crate::scene::MAX_CELLS_PER_STEP;

#[inline]
fn finite(v: &Vec2) -> bool {
    v.x.is_finite() && v.y.is_finite()
}

fn non_finite(step: u64, stage: Stage, field: &str, body: usize, location: String) -> Error {
    Error::NonFinite {
        step,
        stage: stage.name().into(),
        field: field.into(),
        body,
        location,
    }
}

/// After particle → grid: nodal masses and velocities are finite.
pub(super) fn nodes_finite(solvers: &[BodySolver], step: u64) -> Result<()> {
    for (bi, s) in solvers.iter().enumerate() {
        if let Some(i) = (0..s.nodes.len()).find(|&i| !(s.mass[i].is_finite() && finite(&s.v_n[i])))
        {
            return Err(non_finite(
                step,
                Stage::ParticleToGrid,
                "nodal mass or velocity",
                bi,
                format!("node {:?}", s.nodes[i]),
            ));
        }
    }
    Ok(())
}

/// After the material stage: residuals (and the trial stresses behind them) are finite.
pub(super) fn residuals_finite(solvers: &[BodySolver], res: &[Vec<f64>], step: u64) -> Result<()> {
    for (bi, rb) in res.iter().enumerate() {
        if rb.iter().any(|x| !x.is_finite()) {
            let s = &solvers[bi];
            let location = match s.trial.iter().position(|t| !t.stress.is_finite()) {
                Some(q) => format!("point {q}"),
                None => {
                    let i = rb.iter().position(|x| !x.is_finite()).unwrap_or(0) / 2;
                    format!("node {:?}", s.nodes[i])
                }
            };
            return Err(non_finite(
                step,
                Stage::Material,
                "stress or residual",
                bi,
                location,
            ));
        }
    }
    Ok(())
}

/// Nodal velocities after a stage are finite.
pub(super) fn velocities_finite(
    v: &[Vec<Vec2>],
    solvers: &[BodySolver],
    step: u64,
    stage: Stage,
) -> Result<()> {
    for (b, vb) in v.iter().enumerate() {
        if let Some(i) = vb.iter().position(|x| !finite(x)) {
            return Err(non_finite(
                step,
                stage,
                "nodal velocity",
                b,
                format!("node {:?}", solvers[b].nodes[i]),
            ));
        }
    }
    Ok(())
}

/// After the contact solve: the impulses are finite.
pub(super) fn impulses_finite(contacts: &[Contact], step: u64) -> Result<()> {
    match contacts
        .iter()
        .find(|c| !(c.impulse[0].is_finite() && c.impulse[1].is_finite()))
    {
        Some(c) => Err(non_finite(
            step,
            Stage::ContactSolve,
            "contact impulse",
            c.b,
            format!("boundary marker {}", c.marker),
        )),
        None => Ok(()),
    }
}

/// After grid → particle: every point's position, velocity, stress and volume is finite,
/// every volume positive, and every boundary marker finite.
pub(super) fn points_finite(bodies: &[Body], step: u64) -> Result<()> {
    for (bi, b) in bodies.iter().enumerate() {
        let pts = &b.points;
        for q in 0..pts.len() {
            let bad = if !finite(&pts.position[q]) {
                Some("position")
            } else if !finite(&pts.velocity[q]) {
                Some("velocity")
            } else if !pts.state[q].stress.is_finite() {
                Some("stress")
            } else if !pts.volume[q].is_finite() {
                Some("volume")
            } else {
                None
            };
            if let Some(field) = bad {
                return Err(non_finite(
                    step,
                    Stage::GridToParticle,
                    field,
                    bi,
                    format!("point {q}"),
                ));
            }
            if pts.volume[q] <= 0.0 {
                return Err(Error::NonPositiveVolume {
                    step,
                    body: bi,
                    point: q,
                    volume: pts.volume[q],
                });
            }
        }
        if let Some(m) = b.surface.iter().position(|x| !finite(x)) {
            return Err(non_finite(
                step,
                Stage::GridToParticle,
                "boundary marker position",
                bi,
                format!("marker {m}"),
            ));
        }
    }
    Ok(())
}

/// After an attempt: no material point moved more than [`MAX_CELLS_PER_STEP`] cells of
/// `cell` (m) from its position in `before` (the bodies at the start of the step).
pub(super) fn points_within_a_cell(
    bodies: &[Body],
    before: &[Body],
    cell: f64,
    step: u64,
) -> Result<()> {
    let limit = MAX_CELLS_PER_STEP * cell;
    let mut worst: Option<(usize, usize, f64)> = None;
    for (bi, (b, b0)) in bodies.iter().zip(before).enumerate() {
        for (pi, (x, x0)) in b
            .points
            .position
            .iter()
            .zip(&b0.points.position)
            .enumerate()
        {
            let d = (x - x0).norm();
            if d > limit && worst.is_none_or(|(_, _, w)| d > w) {
                worst = Some((bi, pi, d));
            }
        }
    }
    match worst {
        Some((body, point, d)) => Err(Error::MovedTooFar {
            step,
            body,
            point,
            cells: d / cell,
            limit: MAX_CELLS_PER_STEP,
        }),
        None => Ok(()),
    }
}
