//! The planetary roller screw model of `docs/model.md`: parameters, derived quantities,
//! state layout, contact and friction laws, the right-hand side and the energy terms.

pub mod bondgraph;
pub mod clearance;
pub mod contact;
pub mod derived;
pub mod friction;
pub mod layout;
pub mod params;
pub mod plant;
pub mod real;
pub mod rhs;
pub mod series;

pub use clearance::{Clearances, Interface};
pub use contact::{Every, FlankSums, Leading};
pub use derived::Derived;
pub use layout::{Layout, Slot};
pub use params::{Params, MAX_ROLLERS, MAX_THREADS, PARAMS};
pub use plant::{Plant, PlantConstants};
pub use real::{Real, Value};
pub use rhs::{energy, nut_displacement, rhs, rhs_with, Aux, Drive};
pub use series::Engaged;
