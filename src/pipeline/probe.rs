//! The step's stages up to its first contact solve, on fresh workspace, for benches and
//! tests that time or solve the contact problem a step meets ([`Scene::contact_problem`]).

use super::stages::{self, Nodal};
use crate::contact::delassus::{BodyDelassus, Entry};
use crate::contact::Contact;
use crate::error::Result;
use crate::math::Vec2;
use crate::mpm::BodySolver;
use crate::scene::Scene;

/// Everything the first Newton iteration of the scene's next step has computed when it
/// reaches the contact solve (paper §2.3): the bodies' solvers (grid, factors), the free
/// velocity, the contacts warm-started as the step starts them, and the Delassus operator.
pub struct ContactProblem {
    /// One solver per body, with its assembled and factorised iteration matrix.
    pub solvers: Vec<BodySolver>,
    /// The nodal velocity without contact impulses (m/s).
    pub v_free: Nodal<Vec2>,
    /// The detected contacts with their warm-start impulses (N·s/m) and free local
    /// velocities (m/s).
    pub contacts: Vec<Contact>,
    /// Each body's block of W (m/s per N·s/m).
    pub ops: Vec<BodyDelassus>,
    /// Each body's contact entries into its block of W.
    pub entries: Vec<Vec<Entry>>,
    /// Components per contact: 2 with friction, 1 without.
    pub dims: usize,
}

impl Scene {
    /// The contact problem of the next step's first Newton iteration at the current step
    /// size, built by the step's own stages ([`stages`]) in the order of
    /// [`Scene::step`], on fresh solvers: the scene is not changed.
    pub fn contact_problem(&self) -> Result<ContactProblem> {
        let plan = self.plan();
        let p = self.step_params(self.step_size.current_dt.min(self.settings.dt));
        let cell = self.grid.cell;
        let mut solvers: Vec<BodySolver> =
            self.bodies.iter().map(|_| BodySolver::default()).collect();
        stages::particle_to_grid(
            &mut solvers,
            &self.bodies,
            &self.materials,
            cell,
            self.gravity_of(&plan),
        );
        let mut contacts = if plan.walls || plan.body_contact {
            let input = self.detection_input(&plan);
            stages::detect_contacts(&self.bodies, &solvers, &input, &p, &self.settings.contact)
        } else {
            Vec::new()
        };
        let v: Nodal<Vec2> = solvers.iter().map(|sv| sv.v_n.clone()).collect();
        let res = stages::material(&mut solvers, &self.bodies, &self.materials, &v, &p);
        stages::factorize(&mut solvers, &self.bodies, &p, self.step_count)?;
        let v_free = stages::free_velocity(&solvers, &v, res);
        let dims = if plan.friction { 2 } else { 1 };
        let (ops, entries) = stages::delassus_operator(&mut contacts, &solvers, &v_free, dims);
        Ok(ContactProblem {
            solvers,
            v_free,
            contacts,
            ops,
            entries,
            dims,
        })
    }
}
