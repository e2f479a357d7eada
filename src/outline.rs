//! A body's outline: the region its material points fill and the closed boundary
//! polyline its markers start on. Contact detection, the transfers and the output work on
//! the points and the polyline only, so a new kind of grain (a polygon, an ellipse, any
//! closed outline) is one more variant here.

use crate::error::{Error, Result};
use crate::math::Vec2;

/// The outline of a body at its creation (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outline {
    /// A disc of `radius` (m) centred at `center` (m).
    Disc { center: Vec2, radius: f64 },
}

impl Outline {
    /// Checks the outline's parameters: a finite, positive size and finite coordinates.
    pub fn check(&self) -> Result<()> {
        match *self {
            Outline::Disc { center, radius } => {
                if !(radius > 0.0 && radius.is_finite()) {
                    return Err(Error::range("radius", radius, "allowed (0, inf) m"));
                }
                if !(center.x.is_finite() && center.y.is_finite()) {
                    return Err(Error::range(
                        "center",
                        format!("[{}, {}]", center.x, center.y),
                        "finite coordinates in m",
                    ));
                }
                Ok(())
            }
        }
    }

    /// Corners of the outline's bounding box (m).
    pub fn bounds(&self) -> (Vec2, Vec2) {
        match *self {
            Outline::Disc { center, radius } => (
                Vec2::new(center.x - radius, center.y - radius),
                Vec2::new(center.x + radius, center.y + radius),
            ),
        }
    }

    /// The larger side of the bounding box (m).
    pub fn extent(&self) -> f64 {
        match *self {
            Outline::Disc { radius, .. } => 2.0 * radius,
        }
    }

    /// Whether `x` (m) lies strictly inside.
    pub fn contains(&self, x: &Vec2) -> bool {
        match *self {
            Outline::Disc { center, radius } => (x - center).norm() < radius,
        }
    }

    /// Area (m², per metre of depth in plane strain).
    pub fn area(&self) -> f64 {
        match *self {
            Outline::Disc { radius, .. } => std::f64::consts::PI * radius * radius,
        }
    }

    /// The boundary as a closed counter-clockwise polyline with a marker every quarter of
    /// `cell` (m), at least 16: enough to resolve contact gaps and curvature at the grid's
    /// resolution.
    pub fn markers(&self, cell: f64) -> Vec<Vec2> {
        match *self {
            Outline::Disc { center, radius } => {
                let n =
                    ((2.0 * std::f64::consts::PI * radius / (0.25 * cell)).ceil() as usize).max(16);
                (0..n)
                    .map(|k| {
                        let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                        center + radius * Vec2::new(a.cos(), a.sin())
                    })
                    .collect()
            }
        }
    }

    /// The outline in words, for messages ("a disc of radius 0.01 m").
    pub fn describe(&self) -> String {
        match *self {
            Outline::Disc { radius, .. } => format!("a disc of radius {radius} m"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The disc's markers lie on its circle, run counter-clockwise (positive shoelace
    /// area), and their polygon's area approaches πR² from below as the cell shrinks (an
    /// inscribed n-gon has area (n/2) R² sin(2π/n), within 2π³R²/(3n²) of πR²); every
    /// marker is inside the bounding box, and `contains` is strict on the boundary.
    #[test]
    fn disc_markers_lie_on_the_circle_counter_clockwise() {
        let (center, radius) = (Vec2::new(0.3, -0.2), 0.01);
        let o = Outline::Disc { center, radius };
        o.check().unwrap();
        let (lo, hi) = o.bounds();
        for cell in [1e-3, 2.5e-4] {
            let m = o.markers(cell);
            let n = m.len() as f64;
            assert!(n >= 16.0);
            let mut area = 0.0;
            for k in 0..m.len() {
                let (a, b) = (m[k], m[(k + 1) % m.len()]);
                area += 0.5 * (a.x * b.y - b.x * a.y);
                assert!(((a - center).norm() - radius).abs() <= 1e-12 * radius);
                assert!(a.x >= lo.x - 1e-15 && a.y >= lo.y - 1e-15);
                assert!(a.x <= hi.x + 1e-15 && a.y <= hi.y + 1e-15);
                assert!(!o.contains(&(center + 1.000001 * (a - center))));
            }
            let exact = 0.5 * n * radius * radius * (2.0 * std::f64::consts::PI / n).sin();
            assert!(
                (area - exact).abs() <= 1e-9 * exact,
                "{area} against {exact}"
            );
            assert!(area < o.area());
        }
        assert!(o.contains(&center));
        assert!(Outline::Disc {
            center,
            radius: -1.0
        }
        .check()
        .is_err());
        let nan = Vec2::new(f64::NAN, 0.0);
        assert!(Outline::Disc {
            center: nan,
            radius
        }
        .check()
        .is_err());
    }
}
