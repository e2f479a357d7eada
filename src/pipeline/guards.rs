//! Guards at the stage boundaries of a step: a NaN or infinity, a point volume ≤ 0, or a
//! point that moved more than [`MAX_CELLS_PER_STEP`] cells, is an error that names the
//! step, stage, body and point or node; the step driver then retries the step with a
//! smaller dt.

use crate::body::{nearest_on_polyline, Body};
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

/// After an attempt: no body moved more than [`MAX_CELLS_PER_STEP`] cells of `cell` (m)
/// from where it was in `before` (the bodies at the start of the step), as the contact
/// geometry sees it. A body passes when none of its material points moved that far, or
/// else when its boundary did not ([`boundary_motion`]): a disc spinning about its centre
/// moves its points along its own outline, which changes no gap (the frictionless discs of
/// a slow compaction spin by up to 0.2 rad a step at long steps, see docs/decisions.md).
/// The error names the point that moved farthest in a body whose boundary moved too far.
pub(super) fn points_within_a_cell(
    bodies: &[Body],
    before: &[Body],
    cell: f64,
    step: u64,
) -> Result<()> {
    let limit = MAX_CELLS_PER_STEP * cell;
    let mut worst: Option<(usize, usize, f64)> = None;
    for (bi, (b, b0)) in bodies.iter().zip(before).enumerate() {
        let farthest = b
            .points
            .position
            .iter()
            .zip(&b0.points.position)
            .map(|(x, x0)| (x - x0).norm())
            .enumerate()
            .fold(None, |w: Option<(usize, f64)>, (pi, d)| {
                if d > limit && w.is_none_or(|(_, wd)| d > wd) {
                    Some((pi, d))
                } else {
                    w
                }
            });
        let Some((pi, d)) = farthest else { continue };
        if boundary_motion(b, b0, limit) <= limit {
            continue;
        }
        if worst.is_none_or(|(_, _, w)| d > w) {
            worst = Some((bi, pi, d));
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

/// How far the boundary of a body moved from `before` to `after` (m), as a bound on what a
/// contact gap sees: |d| + max_k dist(x_k − d, Γ₀), with d the mean displacement of the
/// body's material points, x_k its boundary markers after the step and Γ₀ its boundary
/// polyline before it. A translation counts in full, a deformation by how far the outline
/// moved, and a rotation by how far it moves the outline off itself: nothing for a disc
/// about its centre, in full for the corner of a square. Distances are searched up to
/// `reach` (m); a marker farther off counts as 2 `reach`, past any limit at or below
/// `reach`.
pub(super) fn boundary_motion(after: &Body, before: &Body, reach: f64) -> f64 {
    let n = after.points.position.len().max(1) as f64;
    let d = after
        .points
        .position
        .iter()
        .zip(&before.points.position)
        .fold(Vec2::zeros(), |a, (x, x0)| a + (x - x0))
        / n;
    let shift = d.norm();
    if shift > reach {
        return shift;
    }
    let off = after
        .surface
        .iter()
        .map(|x| {
            nearest_on_polyline(&before.surface, &(x - d), reach)
                .map_or(2.0 * reach, |near| near.distance.abs())
        })
        .fold(0.0f64, f64::max);
    shift + off
}

#[cfg(test)]
mod tests {
    use super::*;

    const CELL: f64 = 1e-3;

    /// A disc of 6 cells' radius at the origin, 2×2 points per cell.
    fn disc() -> Body {
        Body::disc(
            0,
            0,
            1000.0,
            Vec2::zeros(),
            6.0 * CELL,
            CELL,
            2,
            Vec2::zeros(),
        )
        .unwrap()
    }

    /// `b` with every point and marker mapped by `f`.
    fn moved(b: &Body, f: impl Fn(&Vec2) -> Vec2) -> Body {
        let mut m = b.clone();
        for x in m.points.position.iter_mut().chain(m.surface.iter_mut()) {
            *x = f(x);
        }
        m
    }

    fn rotate(a: f64) -> impl Fn(&Vec2) -> Vec2 {
        move |x| Vec2::new(a.cos() * x.x - a.sin() * x.y, a.sin() * x.x + a.cos() * x.y)
    }

    #[test]
    fn a_spinning_disc_passes_and_a_shift_a_growth_or_a_spinning_square_does_not() {
        let d = disc();
        // Spin by 0.3 rad: the rim points move 1.8 cells, along the outline. The markers
        // lie on the circle and the outline is the polygon through them, so a rotated
        // marker lies off it by at most a chord's sagitta, s²/(8R) for marker spacing
        // s ≤ 1 cell: 1/48 cell at R = 6 cells. 0.05 cell bounds it.
        let spun = moved(&d, rotate(0.3));
        let rim = spun.points.position.iter().zip(&d.points.position);
        assert!(rim.map(|(x, x0)| (x - x0).norm()).fold(0.0, f64::max) > 1.5 * CELL);
        assert!(boundary_motion(&spun, &d, CELL) < 0.05 * CELL);
        assert!(points_within_a_cell(&[spun], std::slice::from_ref(&d), CELL, 0).is_ok());
        // A shift of 1.5 cells counts in full.
        let shifted = moved(&d, |x| x + Vec2::new(1.5 * CELL, 0.0));
        assert!(boundary_motion(&shifted, &d, CELL) >= 1.5 * CELL - 1e-12);
        assert!(points_within_a_cell(&[shifted], std::slice::from_ref(&d), CELL, 0).is_err());
        // A growth of the radius by 1.2 cells: the outline moves by 1.2 cells.
        let grown = moved(&d, |x| x * (7.2 / 6.0));
        assert!(points_within_a_cell(&[grown], std::slice::from_ref(&d), CELL, 0).is_err());
        // A square of half-width 6 cells spun by 0.3 rad: its corners (8.49 cells out)
        // leave the old outline by 8.49 sin(45° + 17.2°) − 6 = 1.5 cells, within the
        // 0.05 cell of a marker's sagitta (the markers lie on the square's sides).
        let h = 6.0 * CELL;
        let mut square = d.clone();
        square.surface = (0..96)
            .map(|k| {
                let (side, t) = (k / 24, (k % 24) as f64 / 24.0);
                let s = -h + 2.0 * h * t;
                match side {
                    0 => Vec2::new(s, -h),
                    1 => Vec2::new(h, s),
                    2 => Vec2::new(-s, h),
                    _ => Vec2::new(-h, -s),
                }
            })
            .collect();
        square.points.position = (0..24 * 24)
            .map(|k| {
                Vec2::new(
                    -h + (0.5 + (k % 24) as f64) * h / 12.0,
                    -h + (0.5 + (k / 24) as f64) * h / 12.0,
                )
            })
            .collect();
        let n = square.points.position.len();
        square.points.velocity = vec![Vec2::zeros(); n];
        let spun_square = moved(&square, rotate(0.3));
        let m = boundary_motion(&spun_square, &square, 2.0 * CELL);
        let corner = (h * 2f64.sqrt() * (std::f64::consts::FRAC_PI_4 + 0.3).sin() - h) / CELL;
        assert!(
            (m / CELL - corner).abs() < 0.05,
            "{} cells, {corner} expected",
            m / CELL
        );
        assert!(points_within_a_cell(&[spun_square], &[square], CELL, 0).is_err());
    }
}
