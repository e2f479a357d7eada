//! Particle → grid and grid → particle transfers of one body (paper §2.2, Eq. 4 for the
//! volume update).

use super::stencil::{active, stress_force};
use super::{BodySolver, Kinematics, NodeWeights, StepParams, NO_SLOT};
use crate::body::Body;
use crate::grid::Patch;
use crate::material::Volumetric;
use crate::math::{Mat2, Vec2};
use crate::shape::Stencil;

/// Exact integration of a body's rigid spin over a step.
///
/// The position update x ← x + Δu moves points along straight lines. For a body turning
/// by φ in the step (Δu = φ k × (x − c)) that is the map I + φJ (J the 90° rotation), a
/// rotation combined with a uniform stretch by √(1 + φ²): the body would grow by the area
/// fraction φ² per step, and with it its volume V ← det(I + ∇Δu)V (Eq. 4), without any
/// stress to resist it. The correction replaces the linearised rotation by the rotation
/// R(φ): every point and boundary marker is moved by A (x − c) more, A = R(φ) − I − φJ,
/// and the volume ratio is det(I + ∇Δu + A). A rigid turn then keeps every volume; a
/// deformation without spin (φ = 0) is unchanged; A = O(φ²), so the strain increment
/// sym ∇Δu that the material sees is left as it is.
#[derive(Clone, Copy, Debug)]
struct SpinCorrection {
    /// A = R(φ) − I − φJ (-).
    a: Mat2,
    /// The centre c (m).
    center: Vec2,
}

impl SpinCorrection {
    fn none() -> Self {
        SpinCorrection {
            a: Mat2::zeros(),
            center: Vec2::zeros(),
        }
    }

    /// The correction of a spin by `phi` (rad) about `center` (m).
    fn new(phi: f64, center: Vec2) -> Self {
        let (s, c) = phi.sin_cos();
        SpinCorrection {
            a: Mat2::new(c - 1.0, phi - s, s - phi, c - 1.0),
            center,
        }
    }

    /// The extra displacement A (x − c) of the point `x` (m).
    fn offset(&self, x: &Vec2) -> Vec2 {
        self.a * (x - self.center)
    }

    /// det(I + G + A)/det(I + G) for a point gradient G = ∇Δu (-).
    fn volume_factor(&self, g: &Mat2) -> f64 {
        let base = (Mat2::identity() + g).determinant();
        if base > 0.0 {
            (Mat2::identity() + g + self.a).determinant() / base
        } else {
            1.0
        }
    }
}

impl BodySolver {
    /// Particle → grid with the standard volumetric strain, see
    /// [`particle_to_grid_with`](Self::particle_to_grid_with).
    pub fn particle_to_grid(&mut self, body: &Body, cell: f64, gravity: Vec2) {
        self.particle_to_grid_with(body, cell, gravity, Volumetric::Standard)
    }

    /// Particle → grid: nodal mass, velocity vⁿ, internal force at n, body force; with
    /// [`Volumetric::FBar`] also the cell groups, and the force at n is the B̄ one.
    pub fn particle_to_grid_with(
        &mut self,
        body: &Body,
        cell: f64,
        gravity: Vec2,
        volumetric: Volumetric,
    ) {
        self.activate_nodes(body, cell);
        self.ghost_built = false;
        self.ghost_lines.clear();
        self.ghost_gamma = 0.0;
        self.ghost_hold = 0.0;
        self.ghost_rest.clear();
        self.cell = cell;
        let pts = &body.points;
        self.f_ext = self.mass.iter().map(|m| *m * gravity).collect();
        self.f_n = vec![Vec2::zeros(); self.nodes.len()];
        for p in 0..pts.len() {
            let sig = pts.state[p].stress;
            let v = pts.volume[p];
            let st = &self.stencils[p];
            for (k, s) in active(&self.slots[p]) {
                self.f_n[s] -= v * stress_force(&sig, &st.g(k));
            }
        }
        let reuse = self.fbar.take().unwrap_or_default();
        self.fbar = match volumetric {
            Volumetric::Standard => None,
            Volumetric::FBar => Some(self.projection(body, reuse)),
        };
        if self.fbar.is_some() {
            self.start_force_fbar(body);
        }
    }

    /// The points' stencils, the nodal mass and momentum, and the active nodes: those
    /// where the body has (non-denormal) mass.
    fn activate_nodes(&mut self, body: &Body, cell: f64) {
        let pts = &body.points;
        let (lo, hi) = body.bounds();
        self.patch = Patch::covering(lo, hi, cell);
        let np = self.patch.len();
        let mut mass = vec![0.0; np];
        let mut mom = vec![Vec2::zeros(); np];
        self.stencils.clear();
        self.stencils
            .extend(pts.position.iter().map(|x| Stencil::at(x, cell)));
        for (p, st) in self.stencils.iter().enumerate() {
            for k in 0..16 {
                if st.w(k) > 0.0 {
                    let l = self.patch.local(st.node(k)).expect("stencil inside patch");
                    mass[l] += st.w(k) * pts.mass[p];
                    mom[l] += st.w(k) * pts.mass[p] * pts.velocity[p];
                }
            }
        }
        let mean_mass = pts.mass.iter().sum::<f64>() / pts.len().max(1) as f64;
        let thr = 1e-14 * mean_mass;
        self.slot_of.clear();
        self.slot_of.resize(np, NO_SLOT);
        self.nodes.clear();
        self.mass.clear();
        self.v_n.clear();
        for l in 0..np {
            if mass[l] > thr {
                self.slot_of[l] = self.nodes.len() as u32;
                self.nodes.push(self.patch.global(l));
                self.mass.push(mass[l]);
                self.v_n.push(mom[l] / mass[l]);
            }
        }
        self.slots.clear();
        for st in &self.stencils {
            let mut s = [NO_SLOT; 16];
            for (k, sk) in s.iter_mut().enumerate() {
                if st.w(k) > 0.0 {
                    let l = self.patch.local(st.node(k)).expect("stencil inside patch");
                    *sk = self.slot_of[l];
                }
            }
            self.slots.push(s);
        }
    }

    /// With the projection: the start pressure shift of each point (see
    /// `residual_fbar`), and the force at n made the B̄ one, f = −Σ V B̄ᵀσ, in which the
    /// point's own in-plane mean stress s = ½(σxx + σyy) acting through ∇N is replaced by
    /// the projected ŝ.
    fn start_force_fbar(&mut self, body: &Body) {
        let pts = &body.points;
        let Some(pr) = self.fbar.as_mut() else {
            return;
        };
        let m: Vec<f64> = pts.state.iter().map(|st| st.stress.trace() / 3.0).collect();
        let (mut acc, mut proj) = (Vec::new(), Vec::new());
        pr.smooth(&m, &pts.volume, &mut acc, &mut proj);
        pr.pressure_shift.clear();
        pr.pressure_shift
            .extend(proj.iter().zip(&m).map(|(a, b)| a - b));
        let sm: Vec<f64> = pts
            .state
            .iter()
            .map(|st| 0.5 * (st.stress.xx + st.stress.yy))
            .collect();
        let (mut acc, mut proj) = (Vec::new(), Vec::new());
        pr.smooth(&sm, &pts.volume, &mut acc, &mut proj);
        for p in 0..pts.len() {
            let c = pts.volume[p] * (proj[p] - sm[p]);
            let st = &self.stencils[p];
            for (k, s) in active(&self.slots[p]) {
                self.f_n[s] -= c * st.g(k);
            }
        }
    }

    /// Grid → particle with the final iterate `v` (after [`residual`] at that `v`):
    /// velocities (FLIP/PIC blend), positions, displacement, volume (Eq. 4), stress, and the
    /// boundary markers.
    pub fn grid_to_particle(&self, body: &mut Body, v: &[Vec2], p: &StepParams, cell: f64) {
        let du = self.increment(v, p);
        let spin = self.spin_correction(body, p);
        let pts = &mut body.points;
        pts.deformation.resize(pts.len(), Mat2::identity());
        for q in 0..pts.len() {
            let st = &self.stencils[q];
            let mut vp = Vec2::zeros();
            let mut dvp = Vec2::zeros();
            let mut dx = Vec2::zeros();
            for (k, s) in active(&self.slots[q]) {
                vp += st.w(k) * v[s];
                dvp += st.w(k) * (v[s] - self.v_n[s]);
                dx += st.w(k) * du[s];
            }
            pts.velocity[q] = p.flip * (pts.velocity[q] + dvp) + (1.0 - p.flip) * vp;
            let dx = dx + spin.offset(&pts.position[q]);
            pts.position[q] += dx;
            pts.displacement[q] += dx;
            // F-bar: the projected J̄ (the volume change the stress saw), which keeps the
            // body's total volume Σ V J exactly and each point's volume in step with its
            // pressure. Both carry the spin correction's det(I + G + A)/det(I + G).
            pts.volume[q] *= match &self.fbar {
                None => (Mat2::identity() + self.grad_du[q] + spin.a).determinant(),
                Some(pr) => pr.jbar[q] * spin.volume_factor(&self.grad_du[q]),
            };
            pts.state[q] = self.trial[q];
            pts.deformation[q] = (Mat2::identity() + self.grad_du[q] + spin.a) * pts.deformation[q];
        }
        // Boundary markers move with the grid displacement interpolated with the weights
        // the contacts use (renormalised over the nodes that carry mass), so a contact
        // closes exactly the gap its marker closes.
        for x in body.surface.iter_mut() {
            if let Some(w) = NodeWeights::at(self, x, cell) {
                *x += w.interpolate(&du) + spin.offset(x);
            }
        }
    }

    /// The body's rigid spin over the step and the correction that integrates it exactly
    /// (see [`SpinCorrection`]), for small kinematics only (finite kinematics measures the
    /// stretch of I + ∇Δu, so its material resists it): φ = Σ_q V_q ½(G_yx − G_xy)_q / Σ V_q,
    /// the volume average of the points' rotation increments G = ∇Δu (rad), about the
    /// points' centroid c = Σ V_q x_q / Σ V_q (m).
    fn spin_correction(&self, body: &Body, p: &StepParams) -> SpinCorrection {
        if p.kinematics != Kinematics::Small {
            return SpinCorrection::none();
        }
        let pts = &body.points;
        let (mut vol, mut phi, mut c) = (0.0, 0.0, Vec2::zeros());
        for (q, g) in self.grad_du.iter().enumerate().take(pts.len()) {
            let v = pts.volume[q];
            vol += v;
            phi += v * 0.5 * (g[(1, 0)] - g[(0, 1)]);
            c += v * pts.position[q];
        }
        if !(vol > 0.0) {
            return SpinCorrection::none();
        }
        SpinCorrection::new(phi / vol, c / vol)
    }
}
