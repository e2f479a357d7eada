//! One deformable body: its material points (structure of arrays) and its boundary,
//! a closed counter-clockwise polyline of massless surface markers advected with the body.
//! The boundary gives contact gaps and normals (docs/design.md, step 3: gaps from boundaries, not
//! from mass overlap) and the particle curvature measure.

use crate::error::{Error, Result};
use crate::material::MaterialState;
use crate::math::{Mat2, Vec2};
use crate::outline::Outline;

/// Material points of one body. Every field's unit is in its doc.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Points {
    /// Position x_p (m).
    pub position: Vec<Vec2>,
    /// Velocity v_p (m/s).
    pub velocity: Vec<Vec2>,
    /// Displacement since the start u_p (m).
    pub displacement: Vec<Vec2>,
    /// Mass m_p (kg per m of thickness); constant (mass conservation, Eq. 1).
    pub mass: Vec<f64>,
    /// Current volume V_p (m² per m of thickness), updated by det(I + ∇Δu) (Eq. 4).
    pub volume: Vec<f64>,
    /// Initial volume (m²).
    pub volume0: Vec<f64>,
    /// Constitutive state (stress in Pa, plastic strain).
    pub state: Vec<MaterialState>,
    /// Deformation gradient F_p = ∂x/∂X (-), the product of the steps' I + ∇Δu (with the
    /// spin correction); it reconstructs the total displacement at the grid nodes for the
    /// ghost hold (`mpm::ghost`). Empty in checkpoints written before it existed: then
    /// the identity at the resume.
    #[serde(default)]
    pub deformation: Vec<Mat2>,
}

impl Points {
    pub fn len(&self) -> usize {
        self.position.len()
    }

    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    pub fn push(&mut self, x: Vec2, v: Vec2, volume: f64, density: f64) {
        self.position.push(x);
        self.velocity.push(v);
        self.displacement.push(Vec2::zeros());
        self.mass.push(volume * density);
        self.volume.push(volume);
        self.volume0.push(volume);
        self.state.push(MaterialState::default());
        self.deformation.push(Mat2::identity());
    }
}

/// A deformable body (one particle).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Body {
    /// Index of the body in its scene.
    pub id: usize,
    /// Index of its material in the scene's material list.
    pub material: usize,
    pub points: Points,
    /// Closed CCW boundary polyline (m).
    pub surface: Vec<Vec2>,
}

/// Most material points one body may have (a guard against a mistyped `cell` or
/// `radius` that would fill the memory).
pub const MAX_POINTS_PER_BODY: usize = 20_000_000;

impl Body {
    /// A disc of radius `radius` (m) centred at `center`: [`Body::filled`] with
    /// [`Outline::Disc`].
    #[allow(clippy::too_many_arguments)]
    pub fn disc(
        id: usize,
        material: usize,
        density: f64,
        center: Vec2,
        radius: f64,
        cell: f64,
        per_cell: usize,
        velocity: Vec2,
    ) -> Result<Body> {
        let outline = Outline::Disc { center, radius };
        Body::filled(id, material, density, &outline, cell, per_cell, velocity)
    }

    /// A body that fills `outline` with `per_cell`×`per_cell` points per grid cell of size
    /// `cell` (m): the points at the cell sub-centres that fall inside, of density
    /// `density` (kg/m³) and velocity `velocity` (m/s), their volumes scaled so that they
    /// sum to the outline's exact area; its boundary markers are the outline's
    /// ([`Outline::markers`]).
    #[allow(clippy::too_many_arguments)]
    pub fn filled(
        id: usize,
        material: usize,
        density: f64,
        outline: &Outline,
        cell: f64,
        per_cell: usize,
        velocity: Vec2,
    ) -> Result<Body> {
        outline.check()?;
        if per_cell == 0 || per_cell > 8 {
            return Err(Error::range("points_per_cell", per_cell, "allowed 1 to 8"));
        }
        let sub = cell / per_cell as f64;
        let (lo, hi) = outline.bounds();
        // Refuse before allocating: the candidate lattice spans (extent/sub + 3)² sites.
        let span = outline.extent() / sub + 3.0;
        let reach = lo.abs().max().max(hi.abs().max()) / sub;
        if !(span * span <= MAX_POINTS_PER_BODY as f64 && reach < 1e15) {
            return Err(Error::Scene(format!(
                "{} on points {sub:e} m apart (cell {cell:e} m, {per_cell}×{per_cell} per \
                 cell) has about {:.1e} material points; at most {MAX_POINTS_PER_BODY:.0e} \
                 per body are allowed: use a larger `cell`",
                outline.describe(),
                outline.area() / (sub * sub)
            )));
        }
        let lo_i = (lo.x / sub).floor() as i64 - 1;
        let hi_i = (hi.x / sub).ceil() as i64 + 1;
        let lo_j = (lo.y / sub).floor() as i64 - 1;
        let hi_j = (hi.y / sub).ceil() as i64 + 1;
        let mut xs = Vec::new();
        for j in lo_j..=hi_j {
            for i in lo_i..=hi_i {
                let x = Vec2::new((i as f64 + 0.5) * sub, (j as f64 + 0.5) * sub);
                if outline.contains(&x) {
                    xs.push(x);
                }
            }
        }
        if xs.is_empty() {
            return Err(Error::Scene(format!(
                "{} is smaller than one point spacing ({sub} m): refine `cell`",
                outline.describe()
            )));
        }
        let vol = outline.area() / xs.len() as f64;
        let mut points = Points::default();
        for x in xs {
            points.push(x, velocity, vol, density);
        }
        Ok(Body {
            id,
            material,
            points,
            surface: outline.markers(cell),
        })
    }

    /// Bounding box of points and surface (m).
    pub fn bounds(&self) -> (Vec2, Vec2) {
        let mut lo = Vec2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = -lo;
        for x in self.points.position.iter().chain(self.surface.iter()) {
            lo = lo.inf(x);
            hi = hi.sup(x);
        }
        (lo, hi)
    }

    /// Total mass (kg/m).
    pub fn mass(&self) -> f64 {
        self.points.mass.iter().sum()
    }

    /// Total volume Σ V_p (m²).
    pub fn volume(&self) -> f64 {
        self.points.volume.iter().sum()
    }

    /// Area enclosed by the boundary polyline (m²).
    pub fn surface_area(&self) -> f64 {
        polygon_area(&self.surface)
    }

    /// Linear momentum Σ m_p v_p (kg·m/s per m).
    pub fn momentum(&self) -> Vec2 {
        self.points
            .mass
            .iter()
            .zip(&self.points.velocity)
            .map(|(m, v)| *m * v)
            .sum()
    }

    /// Kinetic energy ½ Σ m v² (J/m).
    pub fn kinetic_energy(&self) -> f64 {
        self.points
            .mass
            .iter()
            .zip(&self.points.velocity)
            .map(|(m, v)| 0.5 * m * v.norm_squared())
            .sum()
    }

    /// Centre of mass (m).
    pub fn center_of_mass(&self) -> Vec2 {
        let m = self.mass();
        self.points
            .mass
            .iter()
            .zip(&self.points.position)
            .map(|(mp, x)| *mp * x)
            .sum::<Vec2>()
            / m
    }

    /// Volume average of the stress tensor's in-plane block (Pa).
    pub fn mean_stress(&self) -> Mat2 {
        let v = self.volume();
        let mut s = Mat2::zeros();
        for (st, vp) in self.points.state.iter().zip(&self.points.volume) {
            s += *vp * st.stress.in_plane();
        }
        s / v
    }
}

/// Signed area of a closed polygon (positive when counter-clockwise).
pub fn polygon_area(p: &[Vec2]) -> f64 {
    let n = p.len();
    let mut a = 0.0;
    for k in 0..n {
        let (u, w) = (p[k], p[(k + 1) % n]);
        a += u.x * w.y - w.x * u.y;
    }
    0.5 * a
}

/// Signed distance from `x` to a closed CCW polyline (negative inside) and the outward unit
/// normal of the nearest boundary piece. Returns `None` when every segment is farther than
/// `max_dist` (m) from `x` (cheap rejection for contact detection).
pub fn signed_distance(poly: &[Vec2], x: &Vec2, max_dist: f64) -> Option<(f64, Vec2)> {
    nearest_on_polyline(poly, x, max_dist).map(|n| (n.distance, n.normal))
}

/// The point of a closed CCW polyline nearest to a query point.
#[derive(Clone, Copy, Debug)]
pub struct Nearest {
    /// Signed distance (m), negative when the query point is inside.
    pub distance: f64,
    /// Outward unit normal of the nearest segment (averaged at a shared vertex).
    pub normal: Vec2,
    /// The nearest point on the polyline (m).
    pub point: Vec2,
}

/// Nearest point of a closed CCW polyline to `x`, with the signed distance and the outward
/// normal; `None` when every segment is farther than `max_dist` (m).
pub fn nearest_on_polyline(poly: &[Vec2], x: &Vec2, max_dist: f64) -> Option<Nearest> {
    let n = poly.len();
    let mut best = f64::INFINITY;
    let mut best_normal = Vec2::zeros();
    let mut best_point = *x;
    let mut inside = false;
    for k in 0..n {
        let a = poly[k];
        let b = poly[(k + 1) % n];
        // Crossing-number inside test.
        if (a.y > x.y) != (b.y > x.y) {
            let t = (x.y - a.y) / (b.y - a.y);
            if x.x < a.x + t * (b.x - a.x) {
                inside = !inside;
            }
        }
        let ab = b - a;
        let len2 = ab.norm_squared();
        if len2 == 0.0 {
            continue;
        }
        let t = ((x - a).dot(&ab) / len2).clamp(0.0, 1.0);
        let q = a + t * ab;
        let d = (x - q).norm();
        // Outward normal of a CCW segment: ab rotated by −90°.
        let nrm = Vec2::new(ab.y, -ab.x) / len2.sqrt();
        if d < best - 1e-15 {
            best = d;
            best_normal = nrm;
            best_point = q;
        } else if (d - best).abs() <= 1e-15 {
            // Nearest point is a shared vertex: average the two normals.
            best_normal += nrm;
        }
    }
    if best > max_dist {
        return None;
    }
    let nn = best_normal.norm();
    let normal = if nn > 0.0 {
        best_normal / nn
    } else {
        best_normal
    };
    Some(Nearest {
        distance: if inside { -best } else { best },
        normal,
        point: best_point,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disc_has_exact_area_and_ccw_surface() {
        let b = Body::disc(
            0,
            0,
            1000.0,
            Vec2::new(0.01, 0.02),
            0.005,
            1e-3,
            2,
            Vec2::zeros(),
        )
        .unwrap();
        let area = std::f64::consts::PI * 25e-6;
        assert!((b.volume() - area).abs() < 1e-12 * area);
        // The polygon area approaches πR² from below (inscribed polygon): error ~ (2π/n)²/6.
        let a = b.surface_area();
        assert!(a > 0.0 && (a - area).abs() < 2e-3 * area, "{a} vs {area}");
    }

    #[test]
    fn signed_distance_of_a_disc() {
        let b = Body::disc(0, 0, 1.0, Vec2::zeros(), 1.0, 0.05, 2, Vec2::zeros()).unwrap();
        let (d, n) = signed_distance(&b.surface, &Vec2::new(1.5, 0.0), 10.0).unwrap();
        assert!((d - 0.5).abs() < 1e-3 && (n - Vec2::new(1.0, 0.0)).norm() < 1e-2);
        let (d, n) = signed_distance(&b.surface, &Vec2::new(0.0, -0.7), 10.0).unwrap();
        assert!((d + 0.3).abs() < 1e-3 && (n - Vec2::new(0.0, -1.0)).norm() < 1e-2);
        assert!(signed_distance(&b.surface, &Vec2::new(5.0, 0.0), 1.0).is_none());
    }

    #[test]
    fn bad_disc_is_an_error() {
        assert!(Body::disc(0, 0, 1.0, Vec2::zeros(), -1.0, 0.1, 2, Vec2::zeros()).is_err());
        assert!(Body::disc(0, 0, 1.0, Vec2::zeros(), 1e-6, 0.1, 2, Vec2::zeros()).is_err());
    }
}
