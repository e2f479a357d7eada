//! Rigid walls: half-planes given by a point and an inward unit normal (pointing into the
//! region where the bodies are), moved with a prescribed velocity that the script may
//! compute from time and state (force- or stress-controlled loading).

use crate::error::{Error, Result};
use crate::math::Vec2;

/// What a wall's velocity law can read: the simulated time and the wall's own state.
#[derive(Clone, Copy, Debug)]
pub struct WallQuery {
    /// Time at the start of the step (s).
    pub time: f64,
    /// Force the bodies exerted on the wall during the last step (N/m).
    pub force: Vec2,
    /// Current point on the wall (m).
    pub point: Vec2,
    /// Distance travelled along the normal since the start, positive inward (m).
    pub travel: f64,
}

/// A velocity law for a wall (m/s). `Send`, so that a scene can be moved into and
/// stepped inside a rayon thread pool (`pool.install(|| scene.step())`).
pub trait WallMotion: Send {
    fn velocity(&mut self, q: &WallQuery) -> Result<Vec2>;
}

/// Constant velocity.
pub struct ConstantVelocity(pub Vec2);

impl WallMotion for ConstantVelocity {
    fn velocity(&mut self, _q: &WallQuery) -> Result<Vec2> {
        Ok(self.0)
    }
}

/// The geometry and velocity of a wall for one step (plain data, shareable across threads).
#[derive(Clone, Copy, Debug)]
pub struct WallPlane {
    pub id: usize,
    pub point: Vec2,
    pub normal: Vec2,
    pub friction: f64,
    pub velocity: Vec2,
}

impl WallPlane {
    /// Signed distance of `x` from the wall, positive on the bodies' side (m).
    #[inline]
    pub fn distance(&self, x: &Vec2) -> f64 {
        (x - self.point).dot(&self.normal)
    }
}

/// A rigid wall. Serialised for checkpoints without its velocity law, which the
/// script (or the caller) sets again.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Wall {
    /// Index among the scene's walls.
    pub id: usize,
    /// A point on the wall (m).
    pub point: Vec2,
    /// Unit normal pointing into the bodies' side.
    pub normal: Vec2,
    /// Coulomb friction coefficient with the bodies (-).
    pub friction: f64,
    /// Velocity of the current step (m/s).
    pub velocity: Vec2,
    /// Velocity law; `None` keeps the wall fixed.
    #[serde(skip)]
    pub motion: Option<Box<dyn WallMotion>>,
    /// Force the bodies exerted on the wall during the last step (N/m): −Σ impulses / h.
    pub force: Vec2,
    /// Distance travelled along the normal since the start (m).
    pub travel: f64,
    /// Half length of the segment drawn in the VTK output (m); walls are infinite.
    pub draw_half_length: f64,
}

impl Wall {
    pub fn new(id: usize, point: Vec2, normal: Vec2, friction: f64) -> Result<Wall> {
        let n = normal.norm();
        if !(n.is_finite() && n > 0.0) {
            return Err(Error::BadParameter {
                name: "normal".into(),
                message: "must be a non-zero finite vector".into(),
            });
        }
        if !(point.x.is_finite() && point.y.is_finite()) {
            return Err(Error::BadParameter {
                name: "point".into(),
                message: "must be finite (m)".into(),
            });
        }
        crate::error::check_range("friction", friction, Some((0.0, true)), None, "")?;
        Ok(Wall {
            id,
            point,
            normal: normal / n,
            friction,
            velocity: Vec2::zeros(),
            motion: None,
            force: Vec2::zeros(),
            travel: 0.0,
            draw_half_length: 0.0,
        })
    }

    /// Signed distance of `x` from the wall, positive on the bodies' side (m).
    #[inline]
    pub fn distance(&self, x: &Vec2) -> f64 {
        (x - self.point).dot(&self.normal)
    }

    /// This step's plane.
    pub fn plane(&self) -> WallPlane {
        WallPlane {
            id: self.id,
            point: self.point,
            normal: self.normal,
            friction: self.friction,
            velocity: self.velocity,
        }
    }

    /// Compressive normal force: the component of the force the bodies exert on the wall
    /// that points out of the bodies' side (N/m), ≥ 0 for a unilateral contact.
    pub fn normal_force(&self) -> f64 {
        -self.force.dot(&self.normal)
    }

    /// Evaluates the velocity law at the start of a step.
    pub fn update_velocity(&mut self, time: f64) -> Result<()> {
        let q = WallQuery {
            time,
            force: self.force,
            point: self.point,
            travel: self.travel,
        };
        if let Some(m) = self.motion.as_mut() {
            let v = m.velocity(&q)?;
            if !(v.x.is_finite() && v.y.is_finite()) {
                return Err(Error::Callback(format!(
                    "velocity of wall {} at t = {time} s is not finite",
                    self.id
                )));
            }
            self.velocity = v;
        }
        Ok(())
    }

    /// Moves the wall over one step.
    pub fn advance(&mut self, dt: f64) {
        self.point += dt * self.velocity;
        self.travel += dt * self.velocity.dot(&self.normal);
    }
}
