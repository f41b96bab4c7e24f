//! Benchmark reference only (cargo feature `trivial-model`, built by `scripts/bench.sh` into
//! `target/trivial`): `do_step_to` replaced by one state, x' = -x, solved exactly, through the
//! same FMI layer, to measure the importer's own cost. Never part of the shipped FMU.

use super::state::Z_S;
use super::{Model, ModelError};

impl Model {
    /// The trivial model's step: x(t_end) = x(t) exp(t - t_end).
    pub fn do_step_to(&mut self, t_end: f64) -> Result<usize, ModelError> {
        self.sim.y[Z_S] *= (self.sim.time - t_end).exp();
        self.sim.time = t_end;
        self.variables.outputs.z_s = self.sim.y[Z_S];
        Ok(1)
    }
}
