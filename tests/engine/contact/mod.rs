//! Contact between deformable particles (issue 4): body–body contact of two free discs
//! (momentum, interpenetration, onset), frictionless and Coulomb contact on an incline,
//! a resting column of discs, thread-count independence, and the `contacts.pvd` output.
//! Every tolerance is derived in a comment next to its assert; none is an output of the
//! code itself.

mod body_contacts;
mod friction;
mod threads_and_output;

use mpmcd::material::{LinearElastic, Material};

/// Paper material: E = 10 MPa, ν = 0.45, ρ = 1000 kg/m³.
const YOUNG: f64 = 10e6;
const POISSON: f64 = 0.45;
const DENSITY: f64 = 1000.0;
const G: f64 = 9.81;

fn elastic() -> Material {
    Material::LinearElastic(LinearElastic::new(YOUNG, POISSON, DENSITY).unwrap())
}
