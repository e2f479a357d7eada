//! Pre-processing: geometry that scenes are built from.
//!
//! [`packing`] makes the polydisperse, jammed, isotropic disc packings that the paper's
//! uniaxial compaction starts from (paper §4: 300 discs, diameters "uniform by volume
//! fraction" in [2, 4] mm, prepared by DEM). It is pure geometry and knows nothing of the
//! MPM engine. All lengths are in metres.

mod cells;
mod diameters;
mod friction;
pub mod packing;
mod protocol;
mod relax;
mod soft;

pub use packing::{
    diameter_cdf, diameter_quantile, mean_diameter, sample_diameters, Disc, Other, Packing,
    PackingContact, PackingCoordination, PackingInfo, PackingSpec, Side,
};
