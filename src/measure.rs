//! Measures of a scene that scripts record: mean stress, plastic fraction, and (for
//! assemblies) packing fraction, coordination and curvature.

use crate::math::Mat2;
use crate::scene::Scene;

/// Volume average of the in-plane stress over all points (Pa).
pub fn mean_stress(scene: &Scene) -> Mat2 {
    let mut s = Mat2::zeros();
    let mut v = 0.0;
    for b in &scene.bodies {
        for (st, vp) in b.points.state.iter().zip(&b.points.volume) {
            s += *vp * st.stress.in_plane();
            v += vp;
        }
    }
    if v > 0.0 {
        s / v
    } else {
        s
    }
}

/// Plastic fraction f_p: volume of the points that have yielded over the total volume (-).
pub fn plastic_fraction(scene: &Scene) -> f64 {
    let (mut vp, mut v) = (0.0, 0.0);
    for b in &scene.bodies {
        for (st, vol) in b.points.state.iter().zip(&b.points.volume) {
            v += vol;
            if st.eq_plastic_strain > 0.0 {
                vp += vol;
            }
        }
    }
    if v > 0.0 {
        vp / v
    } else {
        0.0
    }
}

/// Normal force of the body–body contacts of the last step, Σ r_n / h over contacts
/// between two bodies (N/m; wall contacts excluded).
pub fn body_contact_force(scene: &Scene) -> f64 {
    scene
        .contacts
        .iter()
        .filter(|c| matches!(c.a, crate::contact::Partner::Body { .. }))
        .fold(0.0, |f, c| f + c.impulse[0])
        / scene.settings.dt
}

/// Gap between the boundaries of two bodies (m): the smallest signed distance of a
/// boundary marker of either body to the other body's boundary polyline; negative when
/// the boundaries overlap.
pub fn boundary_gap(a: &crate::body::Body, b: &crate::body::Body) -> f64 {
    let one_way = |p: &crate::body::Body, q: &crate::body::Body| {
        p.surface
            .iter()
            .filter_map(|x| crate::body::signed_distance(&q.surface, x, f64::INFINITY))
            .map(|(d, _)| d)
            .fold(f64::INFINITY, f64::min)
    };
    one_way(a, b).min(one_way(b, a))
}
