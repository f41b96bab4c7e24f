//! Pure physics of the quarter car: no FFI types, no `unsafe`, no I/O.
//!
//! Coordinates: vertical displacements are up-positive and measured from static equilibrium
//! (gravity is balanced by the static air-spring and tyre forces), so the equations below carry
//! only dynamic forces. The suspension stroke `z = z_s - z_u` is extension-positive.

#![forbid(unsafe_code)]

pub mod air_spring;
pub mod quarter_car;
pub mod tyre;

pub use air_spring::{
    AirSpring, AirSpringError, AirSpringKind, AirSpringSlopes, AirSpringState, FastSpring,
    SpringPoint, SpringSlopes,
};
pub use quarter_car::{
    AccelerationDerivatives, Accelerations, MechanicalState, QuarterCar, RoadPoint,
};
pub use tyre::{Tyre, TyreForce};
