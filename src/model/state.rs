//! The solver's state vector: the mechanics (4), the Wk filter (8) and the integrals behind
//! the running statistics (5), in the order of the Model Exchange states
//! (`model_description::STATES`).

use nalgebra::SVector;

use crate::comfort::WK_STATES;

pub(super) const Z_S: usize = 0;
pub(super) const VZ_S: usize = 1;
pub(super) const Z_U: usize = 2;
pub(super) const VZ_U: usize = 3;
/// First of the Wk filter's states.
pub(super) const WK: usize = 4;
/// Integral of a_w^2 over the evaluation window.
pub(super) const INT_AW2: usize = WK + WK_STATES;
/// Integral of F_t^2.
pub(super) const INT_FT2: usize = INT_AW2 + 1;
/// Integral of z_susp^2.
pub(super) const INT_Z2: usize = INT_AW2 + 2;
/// Integral of a_w^4 (VDV).
pub(super) const INT_AW4: usize = INT_AW2 + 3;
/// Time spent off the road.
pub(super) const INT_OFF: usize = INT_AW2 + 4;
/// Length of the solver's state vector.
pub const STATES: usize = INT_OFF + 1;

pub(super) type State = SVector<f64, STATES>;
