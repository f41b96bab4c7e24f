//! Classical fourth-order Runge-Kutta over [`Config::rhs`] with fixed substeps no longer than
//! `maxSolverStep`. Substeps are cut at the start of the evaluation window and at the 10 ms
//! bins of the MTVV window, so that no substep straddles either, and at the communication
//! point. The right-hand side at the end of a substep is the next one's first stage ("first
//! same as last").

use crate::comfort::{MTVV_BIN, RunningRms};
use crate::physics::{AirSpringError, RoadPoint};

use super::ModelError;
use super::config::Config;
use super::rhs::{ExternalRoad, Instant};
use super::state::{INT_AW2, State};

/// The evolving part: what an FMU state must capture.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Simulation {
    pub time: f64,
    pub y: State,
    pub window_time: f64,
    pub peak_a_w: f64,
    pub running: RunningRms,
    /// The right-hand side at (time, y), kept from the end of the last substep: it is the next
    /// substep's first RK4 stage and the source of the outputs ("first same as last"). Derived
    /// data, not part of a serialized state.
    pub cache: Option<Evaluation>,
}

/// One right-hand-side evaluation and what it was evaluated for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Evaluation {
    pub time: f64,
    pub in_window: bool,
    pub road: RoadPoint,
    pub dy: State,
    pub now: Instant,
}

impl Simulation {
    /// At `time` in state `y`, before any evaluation window.
    pub fn at_rest(time: f64, y: State) -> Self {
        Simulation {
            time,
            y,
            window_time: 0.0,
            peak_a_w: 0.0,
            running: RunningRms::default(),
            cache: None,
        }
    }

    /// Integrates to `t_end`; returns the number of substeps taken.
    #[cfg_attr(feature = "trivial-model", allow(dead_code))]
    pub fn advance(
        &mut self,
        cfg: &Config,
        t_end: f64,
        external: &ExternalRoad,
    ) -> Result<usize, ModelError> {
        let eps = 1e-12 * t_end.abs().max(1.0);
        let mut substeps = 0;
        while t_end - self.time > eps {
            let t = self.time;
            let in_window = t >= cfg.evaluation_start - eps;
            // Next boundary no substep may straddle: window start, then the MTVV bins.
            let boundary = if in_window {
                cfg.evaluation_start + (self.running.completed_bins() + 1) as f64 * MTVV_BIN
            } else {
                cfg.evaluation_start
            };
            let mut step = cfg.max_step.min(t_end - t);
            let mut t_next = if step >= t_end - t - eps {
                t_end
            } else {
                t + step
            };
            let hits_boundary = boundary <= t_next + eps;
            if hits_boundary {
                // A boundary within rounding of the communication point is the point itself,
                // so the FMU's clock stays the importer's.
                t_next = if (t_end - boundary).abs() <= eps {
                    t_end
                } else {
                    boundary
                };
                step = t_next - t;
            }
            let y0 = self.y;
            let discard = |e: AirSpringError| ModelError::Discard {
                message: e.to_string(),
                last_successful_time: t,
            };
            // The road once per distinct time: t, the midpoint (stages 2 and 3), t_next (stage 4
            // and the end).
            let road_start = cfg.road_at(t, external);
            let road_mid = cfg.road_at(t + step / 2.0, external);
            let road_end = cfg.road_at(t_next, external);
            let k1 = match &self.cache {
                Some(c) if c.time == t && c.in_window == in_window && c.road == road_start => c.dy,
                _ => cfg.rhs(road_start, &y0, in_window).map_err(discard)?.0,
            };
            let (k2, _) = cfg
                .rhs(road_mid, &(y0 + k1 * (step / 2.0)), in_window)
                .map_err(discard)?;
            let (k3, _) = cfg
                .rhs(road_mid, &(y0 + k2 * (step / 2.0)), in_window)
                .map_err(discard)?;
            let (k4, _) = cfg
                .rhs(road_end, &(y0 + k3 * step), in_window)
                .map_err(discard)?;
            let y1 = y0 + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (step / 6.0);
            if !y1.iter().all(|v| v.is_finite()) {
                return Err(ModelError::Discard {
                    message: "the state became non-finite (the suspension left its physical range)"
                        .into(),
                    last_successful_time: t,
                });
            }
            // The new state must be inside the spring's domain too; its right-hand side is the
            // next substep's first stage.
            let in_window_next = t_next >= cfg.evaluation_start - eps;
            let (dy_end, now) = cfg.rhs(road_end, &y1, in_window_next).map_err(discard)?;
            self.cache = Some(Evaluation {
                time: t_next,
                in_window: in_window_next,
                road: now.road,
                dy: dy_end,
                now,
            });
            self.y = y1;
            self.time = t_next;
            if in_window {
                self.window_time += step;
                self.running.accumulate(y1[INT_AW2] - y0[INT_AW2]);
                if hits_boundary {
                    self.running.close_bin();
                }
                self.peak_a_w = self.peak_a_w.max(now.a_w.abs());
            }
            substeps += 1;
        }
        Ok(substeps)
    }
}
