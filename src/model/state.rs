//! The solver's state vector: the mechanics (4), the Wk filter (8) and the integrals behind
//! the running statistics (5), in the order of the Model Exchange states
//! (`model_description::STATES`).

use nalgebra::SVector;

use crate::comfort::WK_STATES;

// Positions generated from the <States> of the model source.
pub(super) use crate::model_description::state::{
    INT_AW2, INT_AW4, INT_FT2, INT_OFF, INT_Z2, VZ_S, VZ_U, Z_S, Z_U,
};
use crate::model_description::state::{WK_X1, WK_X8};
/// First of the Wk filter's states.
pub(super) const WK: usize = WK_X1;
// The Wk filter's states are one block, as `WkFilter` expects.
const _: () = assert!(WK_X8 + 1 - WK_X1 == WK_STATES);
/// Length of the solver's state vector.
pub const STATES: usize = crate::model_description::STATE_COUNT;

pub(super) type State = SVector<f64, STATES>;
