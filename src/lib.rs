//! FMI 2.0 Co-Simulation FMU of a quarter car with an air suspension.
//!
//! Layers, as in the Modelica Reference FMUs: pure physics ([`physics`]), the road
//! ([`road`]), the ISO 2631-1 / DLC evaluation ([`comfort`]), the model that ties them to the
//! variable table and integrates them ([`model`]), and the FMI ABI ([`fmi2`]), which holds the
//! state machine and does no physics. Only the FMI layers ([`fmi2`], [`fmi3`], and their shared
//! C-argument helpers) contain `unsafe`, and the one call that gives freed heap memory back to
//! the OS after an initialization (`os_memory`).

#![deny(unsafe_op_in_unsafe_fn)]

pub mod body;
mod c_args;
pub mod comfort;
pub mod fmi2;
pub mod fmi3;
pub mod model;
pub mod model_description;
pub(crate) mod os_memory;
pub mod physics;
pub mod road;
pub mod state_format;
