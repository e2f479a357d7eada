//! Local contact laws: Signorini (unilateral) and Coulomb friction for one contact, given
//! its 2×2 Delassus block W and the velocity q the contact would have with zero impulse.
//! The solution is exact: no contact, stick, or slip (forward/backward).

/// Solves u = q + W r with  ũ_n = u_n + bias ≥ 0 ⊥ r_n ≥ 0  and, when `mu` > 0,
/// |r_t| ≤ μ r_n with r_t opposite to the slip velocity u_t.
/// `w` = [[Wnn, Wnt], [Wtn, Wtt]]; `with_tangent` false solves the frictionless scalar case.
pub fn solve_local(
    q: [f64; 2],
    bias: f64,
    w: [[f64; 2]; 2],
    mu: f64,
    with_tangent: bool,
) -> [f64; 2] {
    let qn = q[0] + bias;
    if qn >= 0.0 {
        return [0.0, 0.0]; // separating: no contact
    }
    if !with_tangent || mu <= 0.0 {
        // Frictionless: scalar projection; the tangential impulse is zero.
        return [(-qn / w[0][0]).max(0.0), 0.0];
    }
    // Stick: u = 0 in both directions.
    let det = w[0][0] * w[1][1] - w[0][1] * w[1][0];
    if det.abs() > 0.0 {
        let rn = (-qn * w[1][1] + q[1] * w[0][1]) / det;
        let rt = (-q[1] * w[0][0] + qn * w[1][0]) / det;
        if rn >= 0.0 && rt.abs() <= mu * rn {
            return [rn, rt];
        }
        // Slip: r_t = −s μ r_n where s is the sign of the slip velocity; the stick trial
        // tells which way the friction saturates.
        let s = if rt > 0.0 { -1.0 } else { 1.0 };
        let denom = w[0][0] - s * mu * w[0][1];
        if denom > 0.0 {
            let rn = (-qn / denom).max(0.0);
            return [rn, -s * mu * rn];
        }
    }
    [(-qn / w[0][0]).max(0.0), 0.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn residual(q: [f64; 2], bias: f64, w: [[f64; 2]; 2], mu: f64, r: [f64; 2]) -> (f64, f64, f64) {
        let un = q[0] + w[0][0] * r[0] + w[0][1] * r[1] + bias;
        let ut = q[1] + w[1][0] * r[0] + w[1][1] * r[1];
        (un, ut, mu * r[0] - r[1].abs())
    }

    #[test]
    fn separating_contact_has_no_impulse() {
        assert_eq!(
            solve_local([1.0, 3.0], 0.0, [[1.0, 0.0], [0.0, 1.0]], 0.5, true),
            [0.0, 0.0]
        );
    }

    #[test]
    fn frictionless_closes_the_gap() {
        let r = solve_local([-2.0, 1.0], 0.5, [[2.0, 0.1], [0.1, 1.0]], 0.0, true);
        assert!((r[0] - 0.75).abs() < 1e-15 && r[1] == 0.0);
    }

    #[test]
    fn stick_and_slip_satisfy_coulomb() {
        let w = [[2.0, 0.2], [0.2, 1.5]];
        for &(q, mu) in &[([-1.0, 0.1], 0.5), ([-1.0, 3.0], 0.3), ([-1.0, -3.0], 0.3)] {
            let r = solve_local(q, 0.0, w, mu, true);
            let (un, ut, cone) = residual(q, 0.0, w, mu, r);
            assert!(r[0] >= 0.0 && un.abs() < 1e-12, "normal: {r:?} {un}");
            assert!(cone >= -1e-12, "inside the cone");
            if cone > 1e-12 {
                assert!(ut.abs() < 1e-12, "stick means no slip");
            } else {
                assert!(ut * r[1] <= 1e-12, "friction opposes slip");
            }
        }
    }
}
