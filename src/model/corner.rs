//! The corner module (bodySource = External): the FMU integrates the wheel, tyre and road and
//! takes the body's motion at the mount from the inputs z_body, vz_body; the body model
//! integrates m_s under the force F_body the suspension applies to it.
//!
//! The states z_s, vz_s stay in the state vector (their number is fixed by the model
//! description) and follow the inputs: they are set to z_body, vz_body at the start of every
//! communication step and to the extrapolated body motion at its end, so the outputs z_s, vz_s
//! are the body motion the suspension saw. The laws themselves read the inputs
//! ([`Config::mechanical_state`]), also in Model Exchange, where the importer integrates z_s
//! and vz_s from der(z_s) = vz_s and der(vz_s) = 0 (inputs have no derivatives there).

use crate::model_description::vr;

use super::config::Config;
use super::rhs::ExternalInputs;
use super::solver::Simulation;
use super::state::{VZ_S, Z_S};
use super::{Model, ModelError, REAL_INPUTS, VZ_BODY_INPUT, Z_BODY_INPUT};

/// Outputs whose first time derivative fmi2GetRealOutputDerivatives gives: the force on the
/// body (what a master hands to the body model as an input derivative), the motion and the air
/// spring, which depend on the states and the inputs but not on the internal road (whose
/// second derivative the road does not give) nor on the statistics' window.
pub const OUTPUTS_WITH_DERIVATIVES: [(u32, &str); 10] = [
    (vr::F_body, "F_body"),
    (vr::z_s, "z_s"),
    (vr::vz_s, "vz_s"),
    (vr::z_u, "z_u"),
    (vr::vz_u, "vz_u"),
    (vr::z_susp, "z_susp"),
    (vr::V_e, "V_e"),
    (vr::p_e, "p_e"),
    (vr::k_air, "k_air"),
    (vr::F_air, "F_air"),
];

impl Simulation {
    /// With bodySource = External, puts z_s, vz_s on the body motion the inputs give at the
    /// current time. Only der(z_s) = vz_s of a cached evaluation changes with them: the laws
    /// read the inputs, not these states.
    #[cfg_attr(feature = "trivial-model", allow(dead_code))] // the trivial model steps no body
    #[inline(always)]
    pub(super) fn follow_body(&mut self, cfg: &Config, external: &ExternalInputs) {
        if cfg.external_body() {
            self.follow_external_body(cfg, external);
        }
    }

    /// [`Self::follow_body`]'s work, out of line (a step with the body's own states calls only
    /// the test).
    #[cfg_attr(feature = "trivial-model", allow(dead_code))]
    #[inline(never)]
    fn follow_external_body(&mut self, cfg: &Config, external: &ExternalInputs) {
        let body = cfg.excitation_at(self.time, external).body;
        self.y[Z_S] = body.z;
        self.y[VZ_S] = body.vz;
        if let Some(super::solver::Evaluation {
            end: super::solver::End::Rk4 { dy, .. },
            ..
        }) = self.cache.as_mut()
        {
            dy[Z_S] = body.vz;
        }
    }
}

impl Model {
    /// fmi2GetRealOutputDerivatives: the first time derivative of an output of
    /// [`OUTPUTS_WITH_DERIVATIVES`] at the current time, the directional derivative along the
    /// state derivatives and the inputs' rates. The rates are what the FMU knows: the input
    /// derivatives in force (0 after a step, which consumes them), and with bodySource =
    /// External vz_body for the rate of z_body and the rate of vz_body for the body's
    /// acceleration.
    pub fn output_derivative(&self, value_reference: u32, order: i32) -> Result<f64, ModelError> {
        if order != 1 {
            return Err(ModelError::InvalidCall(format!(
                "output derivative order {order} is not available: only order 1 is \
                 (maxOutputDerivativeOrder = 1)"
            )));
        }
        if !OUTPUTS_WITH_DERIVATIVES
            .iter()
            .any(|&(r, _)| r == value_reference)
        {
            let names: Vec<&str> = OUTPUTS_WITH_DERIVATIVES.iter().map(|(_, n)| *n).collect();
            return Err(ModelError::InvalidCall(format!(
                "value reference {value_reference} has no output derivative; the outputs with \
                 one are {}",
                names.join(", ")
            )));
        }
        let (mut direction, now) = self.evaluation_now()?;
        let mut rates = [0.0; REAL_INPUTS.len()];
        for (rate, d) in rates.iter_mut().zip(self.input_derivatives()) {
            *rate = d[0];
        }
        if self.config()?.external_body() {
            // The body moves as the inputs say, also where the states z_s, vz_s still hold the
            // last step's end (inputs set since).
            let body = now.excitation.body;
            rates[Z_BODY_INPUT] = body.vz;
            rates[VZ_BODY_INPUT] = body.a;
            direction[Z_S] = body.vz;
            direction[VZ_S] = body.a;
        }
        let derivative = self.directional_derivative(&direction, rates)?;
        derivative(value_reference).ok_or_else(|| {
            ModelError::InvalidCall(format!(
                "value reference {value_reference} has no output derivative"
            ))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::config::RoadInput;
    use super::*;
    use crate::model_description::{BodySource, RoadSource};

    fn initialized(setup: impl FnOnce(&mut Model), stop: f64) -> Model {
        let mut m = Model::new();
        setup(&mut m);
        m.setup_experiment(0.0, Some(stop));
        m.initialize().unwrap();
        m
    }

    /// With x_0 the substeps still end where the tyre is on a node of the road grid (for a
    /// car faster than the nodes pass), and x_0 = 0 keeps the nodes at multiples of dx / v.
    #[test]
    fn the_road_nodes_pass_at_x_0_plus_v_t() {
        for x_0 in [0.0, 0.37, -5.123, 1234.5678] {
            let m = initialized(
                |m| {
                    let p = &mut m.variables.parameters;
                    // A stiff tyre on a light wheel makes the car faster than the road's
                    // nodes pass (k_t at its declared maximum).
                    p.k_t = 1e8;
                    p.m_u = 100.0;
                    p.maxSolverStep = 1e-4;
                    p.x_0 = x_0;
                },
                1.0,
            );
            let cfg = m.config().unwrap();
            let interval = cfg
                .road_node_interval
                .expect("the stiff tyre cuts at nodes");
            let RoadInput::Internal { profile, speed, .. } = &cfg.road else {
                panic!("internal road")
            };
            let dx = profile.spacing();
            let mut t = 0.0;
            for _ in 0..50 {
                let node = cfg.next_road_node(t, 1e-12).unwrap();
                assert!(
                    node > t && node <= t + interval * (1.0 + 1e-9),
                    "{x_0}: {t} -> {node}"
                );
                let cells = (x_0 + speed * node) / dx;
                assert!((cells - cells.round()).abs() < 1e-6, "{x_0}: {cells}");
                t = node;
            }
            if x_0 == 0.0 {
                let t = 0.123_456;
                let node = cfg.next_road_node(t, 1e-12).unwrap();
                assert_eq!(node, (((t + 1e-12) / interval).floor() + 1.0) * interval);
            }
        }
    }

    /// In External mode the body states are the extrapolated inputs at the communication
    /// point, the laws see z_body and the force on the body is F_body; in Internal mode the
    /// force on the body is m_s a_s.
    #[test]
    fn the_corner_follows_the_body_inputs() {
        let mut m = initialized(
            |m| {
                let p = &mut m.variables.parameters;
                p.bodySource = BodySource::External;
                p.roadSource = RoadSource::External;
            },
            1.0,
        );
        m.variables.inputs.z_body = 0.01;
        m.variables.inputs.vz_body = 0.2;
        m.set_input_derivative(vr::z_body, 1, 0.2).unwrap();
        m.set_input_derivative(vr::vz_body, 1, -3.0).unwrap();
        m.set_input_derivative(vr::vz_body, 2, 10.0).unwrap();
        m.do_step(0.01).unwrap();
        let o = &m.variables.outputs;
        let h: f64 = 0.01;
        assert_eq!(o.z_s, 0.01 + h * 0.2);
        assert!((o.vz_s - (0.2 - 3.0 * h + 0.5 * 10.0 * h * h)).abs() < 1e-15);
        assert!((o.a_s - (-3.0 + 10.0 * h)).abs() < 1e-12);
        assert!((o.z_susp - (o.z_s - o.z_u)).abs() < 1e-15);
        // The body pulls the wheel up through the spring (extension), the tyre unloads.
        assert!(o.z_u > 0.0 && o.F_body < 0.0, "{} {}", o.z_u, o.F_body);
        // The step consumed the derivatives: the next one holds the inputs.
        m.do_step(0.01).unwrap();
        assert_eq!(m.variables.outputs.z_s, 0.01);
        assert_eq!(m.variables.outputs.a_s, 0.0);

        let mut m = initialized(|m| m.variables.inputs.F_act = 800.0, 1.0);
        m.do_step(0.01).unwrap();
        let o = &m.variables.outputs;
        let m_s = m.variables.parameters.m_s;
        assert!((o.F_body - m_s * o.a_s).abs() < 1e-9 * o.F_body.abs());
        assert!(o.a_s > 0.0);
    }

    /// The output derivative of F_body is its rate along the motion: the difference quotient
    /// of F_body over a short step, in both modes.
    #[test]
    fn the_rate_of_f_body_is_its_difference_quotient() {
        for body in [BodySource::Internal, BodySource::External] {
            let mut m = initialized(
                |m| {
                    let p = &mut m.variables.parameters;
                    p.bodySource = body;
                    p.roadSource = RoadSource::External;
                },
                2.0,
            );
            // Some motion: a road bump and (External) a body moving at constant acceleration.
            m.variables.inputs.q_in = 0.01;
            for _ in 0..20 {
                if body == BodySource::External {
                    m.set_input_derivative(vr::vz_body, 1, 0.5).unwrap();
                }
                m.do_step(0.005).unwrap();
                m.variables.inputs.vz_body = m.variables.outputs.vz_s;
                m.variables.inputs.z_body = m.variables.outputs.z_s;
            }
            m.refresh_outputs().unwrap();
            if body == BodySource::External {
                m.set_input_derivative(vr::vz_body, 1, 0.5).unwrap();
            }
            m.set_input_derivative(vr::z_body, 1, m.variables.inputs.vz_body)
                .unwrap();
            let rate = m.output_derivative(vr::F_body, 1).unwrap();
            let f0 = m.variables.outputs.F_body;
            let h = 1e-5;
            m.do_step(h).unwrap();
            let quotient = (m.variables.outputs.F_body - f0) / h;
            assert!(
                (rate - quotient).abs() <= 1e-3 * quotient.abs(),
                "{body:?}: {rate} vs {quotient}"
            );
            let e = m.output_derivative(vr::F_t, 1).unwrap_err().to_string();
            assert!(e.contains("F_body"), "{e}");
            let e = m.output_derivative(vr::F_body, 2).unwrap_err().to_string();
            assert!(e.contains("only order 1"), "{e}");
        }
    }
}
