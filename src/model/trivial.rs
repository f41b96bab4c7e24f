//! Benchmark reference only (cargo feature `trivial-model`, built by `scripts/bench.sh` into
//! `target/trivial`): the model's integration replaced by one state, x' = -x, solved exactly,
//! through the same FMI layer, to measure the importer's own cost. Never part of the shipped
//! FMU.

use super::state::Z_S;
use super::{Model, ModelError};

impl Model {
    /// The trivial model's step: x(t_end) = x(t) exp(t - t_end).
    /// Its output is stored at once (`_leave_outputs` is the real model's choice).
    pub(super) fn advance_to(
        &mut self,
        elapsed_end: f64,
        _leave_outputs: bool,
    ) -> Result<usize, ModelError> {
        self.sim.y[Z_S] *= (self.sim.time - elapsed_end).exp();
        self.sim.time = elapsed_end;
        self.variables.outputs.z_s = self.sim.y[Z_S];
        Ok(1)
    }
}
