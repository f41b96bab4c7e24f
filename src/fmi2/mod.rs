//! The FMI 2.0 layer (Co-Simulation and Model Exchange): the only module with `unsafe`.
//!
//! - [`calls`]: the FMI calls and the one table of the states each is allowed in;
//! - [`error`]: the one error type, turned into a status and a log line by the guard;
//! - [`model_api`]: the trait a model implements to be served (as the Reference FMUs'
//!   `model.h`); [`quarter_car`] implements it for [`crate::model::Model`], [`vehicle_body`]
//!   for [`crate::body::BodyModel`] (one binary serves both, picked by GUID);
//! - [`instance`]: one instance around any model: state, logger, FMU states, call bodies;
//! - [`registry`]: the live instances and their busy flags (pointers are checked before they
//!   are read; concurrent calls on one instance are refused);
//! - [`published`]: the values fmi2GetReal reads without the busy flag (a sequence lock);
//! - [`exports`]: the `#[no_mangle]` C functions, each a [`calls::Call`] run through one guard
//!   that checks the table, catches panics (fmi2Fatal) and logs errors.
//!
//! The layer does no physics and knows no variable by name: it reads the generated variable
//! table through the trait.

#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::todo,
    clippy::unimplemented
)]
#![deny(clippy::indexing_slicing)]

pub mod calls;
pub mod error;
mod exports;
pub mod instance;
mod logging;
pub mod model_api;
pub(crate) mod published;
mod quarter_car;
pub(crate) mod registry;
mod vehicle_body;

#[cfg(test)]
mod tests;

pub use calls::{Call, Kind, State};
pub use exports::*;
pub use model_api::FmuModel;
