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
